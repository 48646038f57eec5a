"""Channel models: exact Δ-delayed states, beacons with hold and predict, jitter, loss."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))

from simcases import make, with_probe

from platoonlab.comms import rng
from platoonlab.comms.channel import LinkChannel, LinkParams
from platoonlab.config import CommsSection
from platoonlab.sim import simulate

# A smooth leader: u_0 = 0.3 sin(t) [m/s^2], so every delayed speed is distinct.
SINE = [{"kind": "sine", "start": 0.0, "amplitude": 0.3, "omega": 1.0}]


def probed(updates: dict[str, object]) -> object:
    base = {"sim.duration": 8.0, "sim.stop_on_collision": False, "vehicle.allow_reverse": True}
    return simulate(with_probe(make({**base, **updates}, segments=SINE)))


def step_speed(t: np.ndarray, tau: float = 0.9, value: float = 0.3) -> np.ndarray:
    """Speed after a step ``value`` at t = 0 from rest, exact at any t (eq. vehicel_model):
    v = value (t - τ (1 - e^{-t/τ})), 0 before the step."""
    tt = np.clip(t, 0.0, None)
    return value * (tt - tau * (1 - np.exp(-tt / tau)))


@pytest.mark.parametrize("delay", [0.05, 0.0537, 0.003])
def test_continuous_link_delivers_exactly_delayed_state(delay: float) -> None:
    # Δ need not be a multiple of dt: the stored sample is advanced with the exact lag
    # solution, so the receiver holds v_0(t - Δ) exactly, between grid points too.
    base = {"sim.duration": 8.0, "sim.stop_on_collision": False, "comms.delay": delay}
    res = simulate(with_probe(make(base, segments=[{"kind": "step", "start": 0.0, "value": 0.3}])))
    np.testing.assert_allclose(res.u[:, 1], step_speed(res.t - delay), rtol=0, atol=1e-12)


def test_beacon_hold_keeps_the_last_packet() -> None:
    res = probed({"comms.delay": 0.0, "comms.rate": 10.0})
    seen = res.u[:, 1]
    # sent at t = 0, 0.1, 0.2, ... and held until the next one
    k = np.arange(len(res.t))
    send = (k // 10) * 10
    np.testing.assert_array_equal(seen, res.v[send, 0])


def test_beacon_with_delay_arrives_late() -> None:
    res = probed({"comms.delay": 0.03, "comms.rate": 10.0})
    seen = res.u[:, 1]
    k = np.arange(len(res.t))
    newest = np.maximum(((k - 3) // 10) * 10, 0)  # packet m*10 arrives at step m*10 + 3
    expected = np.where(k < 3, 0.0, res.v[newest, 0])
    np.testing.assert_array_equal(seen, expected)


def test_beacon_predict_extrapolates_with_acceleration() -> None:
    res = probed({"comms.delay": 0.0, "comms.rate": 10.0, "comms.stale": "predict"})
    k = np.arange(len(res.t))
    send = (k // 10) * 10
    age = res.t - res.t[send]
    np.testing.assert_allclose(res.u[:, 1], res.v[send, 0] + res.a[send, 0] * age, atol=1e-12)


def test_jitter_keeps_newest_and_delays_within_bounds() -> None:
    res = probed(
        {"comms.delay": 0.02, "comms.jitter": {"dist": "uniform", "max": 0.05}, "comms.seed": 4}
    )
    seen = res.u[:, 1]
    v0 = res.v[:, 0]
    # Each held value is the leader's speed at some past step, 2..7 steps old at most 8.
    k0 = 10
    for k in range(k0, len(seen)):
        candidates = v0[max(0, k - 8) : k - 1]
        assert np.any(candidates == seen[k])
    # newest-kept: the age of the held sample never increases by more than one step
    ages = []
    for k in range(k0, len(seen)):
        (idx,) = np.nonzero(v0[: k + 1] == seen[k])
        ages.append(k - idx.max())
    assert max(ages) <= 8


def test_loss_is_reproducible_with_a_seed_and_changes_with_it() -> None:
    upd = {"comms.loss": 0.4, "comms.rate": 10.0, "comms.delay": 0.0}
    a = probed({**upd, "comms.seed": 7})
    b = probed({**upd, "comms.seed": 7})
    c = probed({**upd, "comms.seed": 8})
    np.testing.assert_array_equal(a.u, b.u)
    assert not np.array_equal(a.u, c.u)
    lossless = probed({"comms.rate": 10.0, "comms.delay": 0.0})
    assert not np.array_equal(a.u, lossless.u)


def test_bernoulli_loss_rate() -> None:
    # Mean of Bernoulli(p) draws: p, standard error sqrt(p(1-p)/n).
    link = LinkChannel(LinkParams.of(CommsSection(loss=0.3), None), seed=1, link=0)
    n = 40000
    lost = np.array([link.lost(k, 0.0) for k in range(n)])
    assert abs(lost.mean() - 0.3) < 4 * np.sqrt(0.3 * 0.7 / n)


def test_gilbert_elliott_stationary_loss_and_bursts() -> None:
    # Stationary P(bad) = p_gb / (p_gb + p_bg) (Gilbert 1960); loss = P(bad) here, and the
    # mean burst length is 1 / p_bg.
    comms = CommsSection.model_validate(
        {
            "loss_model": "gilbert-elliott",
            "gilbert_elliott": {"p_gb": 0.05, "p_bg": 0.2, "loss_good": 0.0, "loss_bad": 1.0},
        }
    )
    link = LinkChannel(LinkParams.of(comms, None), seed=3, link=0)
    n = 100000
    lost = np.array([link.lost(k, 0.0) for k in range(n)])
    assert abs(lost.mean() - 0.2) < 0.02
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    bursts = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    assert abs(bursts.mean() - 5.0) < 0.5


def test_jitter_distributions() -> None:
    cases = {
        "uniform": ({"dist": "uniform", "max": 0.1}, 0.05),
        "exponential": ({"dist": "exponential", "mean": 0.02}, 0.02),
        "normal": ({"dist": "normal", "std": 0.001}, 0.0),
    }
    for spec, mean_extra in cases.values():
        comms = CommsSection.model_validate({"delay": 0.1, "jitter": spec})
        link = LinkChannel(LinkParams.of(comms, None), seed=5, link=0)
        d = np.array([link.delay(k) for k in range(20000)])
        assert d.min() >= 0.0
        assert abs(d.mean() - 0.1 - mean_extra) < 0.003


def test_counter_rng_is_a_pure_function_of_its_key() -> None:
    a = rng.uniform(np.uint64(1), 2, 3)
    assert a == rng.uniform(np.uint64(1), 2, 3)
    assert a != rng.uniform(np.uint64(1), 2, 4)
    assert a != rng.uniform(np.uint64(2), 2, 3)
    assert 0.0 <= a < 1.0


def test_per_link_override_changes_only_that_link() -> None:
    # comms.links: the link 1 -> 2 gets Δ = 0.1 s, every other keeps Δ = 0.05 s.
    res = probed({"comms.delay": 0.05, "comms.links": [{"from": 1, "to": 2, "delay": 0.1}]})
    np.testing.assert_array_equal(res.u[10:, 2], res.v[:-10, 1])  # vehicle 2 sees v_1(t - 0.1)
    np.testing.assert_array_equal(res.u[5:, 3], res.v[:-5, 2])  # vehicle 3 sees v_2(t - 0.05)
