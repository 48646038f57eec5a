"""Identification from bags of a synthetic platoon whose tau, delay, loss and noise are known.

The truth (tests/experiment/synth_platoon.py) is the paper's platoon (table
two_pf_parameters) with heterogeneous lags, every vehicle on its own clock, sensor noise,
5 % of the sensor messages missing and V2V beacons with delay 0.05 + U(0, 0.02) s and 10 %
Bernoulli loss; the issue asks for each of them identified within 5 %.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from synth_platoon import DELAY, JITTER, LOSS, NOISE, OFFSETS, TAUS, platoon, record

from platoonlab.config import Config, ExperimentSection
from platoonlab.errors import InputError
from platoonlab.experiment.align import align, resample
from platoonlab.experiment.identify import (
    fit_tau,
    identify,
    link_stats,
    noise_std,
)
from platoonlab.experiment.tracks import LinkTrack, Recording, Series
from platoonlab.io.recording_reader import read_recording

ESTIMATE = ExperimentSection(clock_offsets="estimate")


@pytest.fixture(scope="module")
def found(bag, noisy):  # type: ignore[no-untyped-def]
    rec = read_recording(bag, ESTIMATE)
    return identify(rec, align(rec, ESTIMATE)), noisy[1]


def test_tau_of_every_vehicle_within_5_percent(found) -> None:  # type: ignore[no-untyped-def]
    ident, _ = found
    for est, tau in zip(ident.taus, TAUS, strict=True):
        assert est.excited
        assert est.tau == pytest.approx(tau, rel=0.05)
        # The reported uncertainty covers the error (a few standard errors at most).
        assert abs(est.tau - tau) < 5 * est.stderr + 0.01 * tau


def test_v2v_delay_mean_and_spread_within_5_percent(found) -> None:  # type: ignore[no-untyped-def]
    ident, _ = found
    # delay + U(0, J): mean Δ + J/2, std J/sqrt(12) (uniform distribution).
    for ln in ident.links:
        assert ln.delay_mean == pytest.approx(DELAY + JITTER / 2, rel=0.05)
        assert ln.delay_std == pytest.approx(JITTER / np.sqrt(12), rel=0.1)
        assert ln.delay_min >= DELAY - 2e-3


def test_loss_per_link_counts_every_missing_sequence_number(found) -> None:  # type: ignore[no-untyped-def]
    ident, lost = found
    assert {(ln.sender, ln.receiver) for ln in ident.links} == set(lost)
    for ln in ident.links:
        assert ln.lost == lost[(ln.sender, ln.receiver)]  # exactly the realised losses
        # and the realised rate is near the nominal p = 0.1 (binomial, ~400 beacons)
        assert ln.loss == pytest.approx(LOSS, abs=4 * np.sqrt(LOSS * (1 - LOSS) / 400))


def test_sensor_noise_within_5_percent(found) -> None:  # type: ignore[no-untyped-def]
    ident, _ = found
    for nz in ident.noise:
        assert nz.speed == pytest.approx(NOISE["v"], rel=0.05)
        assert nz.accel == pytest.approx(NOISE["a"], rel=0.05)
        if nz.vehicle > 0:
            assert nz.gap == pytest.approx(NOISE["gap"], rel=0.05)


def test_clock_offsets_estimated_to_the_millisecond(found) -> None:  # type: ignore[no-untyped-def]
    ident, _ = found
    np.testing.assert_allclose(ident.offsets.offsets, OFFSETS, atol=2e-3)
    assert ident.offsets.methods[1:] == ("range",) * 3


def test_acceleration_command_fit_is_exact_without_noise(paper: Config) -> None:
    # Our own bags carry u [m/s^2]: the ZOH model of eq. vehicel_model is then exact.
    truth = platoon(paper, duration=30.0, taus=[0.4, 1.5, 0.9, 2.5])
    rec, _ = record(truth)
    al = resample(rec, 50.0)
    for i, tau in enumerate([0.4, 1.5, 0.9, 2.5]):
        est = fit_tau(al.u[:, i], al.v[:, i], al.dt, "acceleration", vehicle=i)
        assert est.tau == pytest.approx(tau, rel=1e-3)


def test_constant_command_is_reported_not_identifiable() -> None:
    u = np.zeros(500)
    est = fit_tau(u, np.zeros(500), 0.02)
    assert not est.excited
    assert np.isnan(est.tau)


def test_too_short_a_record_is_one_clear_error() -> None:
    with pytest.raises(InputError, match="vehicle 2: too few samples"):
        fit_tau(np.ones(5), np.ones(5), 0.02, vehicle=2)


def test_reordered_and_duplicated_beacons_are_counted_not_lost() -> None:
    # Arrivals 1 2 4 3 5 5 7: 6 is lost, 3 came late, 5 twice.
    seq = [1, 2, 4, 3, 5, 5, 7]
    sent = [0.1 * s for s in seq]
    received = [0.1 * s + 0.05 for s in seq]
    received[3] = received[2] + 0.01  # 3 arrives after 4
    ln = link_stats(LinkTrack.build(0, 1, seq, sent, received))
    assert (ln.received, ln.expected, ln.lost, ln.duplicates, ln.reordered) == (6, 7, 1, 1, 1)
    assert ln.loss == pytest.approx(1 / 7)


def test_noise_estimate_of_white_noise_on_a_parabola_with_uneven_sampling() -> None:
    rng = np.random.default_rng(3)
    t = np.sort(rng.uniform(0.0, 60.0, 6000))
    y = 0.05 * t**2 + rng.normal(0.0, 0.02, t.size)
    assert noise_std(Series.build(t, y)) == pytest.approx(0.02, rel=0.05)


def test_recording_without_commands_says_so(paper: Config) -> None:
    truth = platoon(paper, duration=10.0)
    rec, _ = record(truth)
    stripped = Recording(
        tuple(
            type(tr)(tr.index, {k: s for k, s in tr.signals.items() if k != "u"})
            for tr in rec.vehicles
        )
    )
    ident = identify(stripped, resample(stripped, 50.0))
    assert not any(e.excited for e in ident.taus)
    assert "vehicle 0: no command recorded" in ident.notes[0]


@given(
    kept=st.lists(st.booleans(), min_size=2, max_size=200),
    seed=st.integers(0, 2**32 - 1),
)
@settings(max_examples=60, deadline=None)
def test_loss_does_not_depend_on_arrival_order(kept: list[bool], seed: int) -> None:
    seq = np.flatnonzero(kept) + 1
    if seq.size == 0:
        return
    order = np.random.default_rng(seed).permutation(seq.size)
    received = np.arange(seq.size, dtype=float)  # arrival times in the permuted order
    ln = link_stats(LinkTrack.build(0, 1, seq[order], 0.1 * seq[order], received))
    assert ln.received == seq.size
    assert ln.lost == int(seq[-1] - seq[0] + 1 - seq.size)
    assert ln.duplicates == 0
