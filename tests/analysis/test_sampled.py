"""The sampled analysis against the continuous one and against the simulator it describes.

Sources: the continuous loop is :mod:`platoonlab.analysis.interconnection` (exact, e^{-jωΔ});
a sampled-data loop converges to its continuous limit as the sampling period goes to 0
(Chen and Francis, "Optimal Sampled-Data Control Systems", Springer 1995, ch. 3: the ZOH
step of a stable plant is exp(A T) = I + A T + O(T^2)); the simulator is
:func:`platoonlab.sim.simulate`, whose stages the lifted model writes out
(:mod:`platoonlab.analysis.sampled_model`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis import analyze
from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.interconnection import build, frequency_response
from platoonlab.analysis.platoon_stability import stability
from platoonlab.analysis.sampled import applies, radius, with_sampled
from platoonlab.analysis.sampled_model import lift, spec_of, timing

OMEGAS = np.array([0.1, 0.3, 1.0, 2.0])


def _fast(rate: float, dt: float) -> dict[str, object]:
    """Every loop at ``rate`` [Hz] on a grid of ``dt`` [s], continuous links (no beacons)."""
    return {
        "sim.dt": dt,
        "controller.rate": rate,
        "lowlevel.rate": rate,
        "comms.rate": None,
        "platoon.vehicles": 3,
        "sim.initial": {"speeds": [10.0] * 3},
    }


def test_platform_timing_is_the_kernels() -> None:
    # 10 Hz controller and beacons, 50 Hz low level on dt = 0.01 s: base grid 0.02 s,
    # hyperperiod 0.1 s, one controller tick and one beacon per hyperperiod.
    t = timing(spec_of(platform()))
    assert t.base == pytest.approx(0.02)
    assert t.steps == 5
    assert t.ctrl.tolist() == [True, False, False, False, False]
    assert t.ll.all()
    assert all(s.tolist() == [True, False, False, False, False] for s in t.send)


def test_rates_to_infinity_converge_to_the_continuous_answer() -> None:
    errors = []
    for rate, dt in ((10.0, 0.01), (100.0, 0.01), (1000.0, 0.001)):
        cfg = platform(_fast(rate, dt))
        harm = sr.Harmonic.of(lift(spec_of(cfg)))
        samp = sr.ratios(harm, OMEGAS)
        cont = frequency_response(cfg, OMEGAS)
        err_p = np.max(np.abs(samp.position - cont.position_ratio) / np.abs(cont.position_ratio))
        err_e = np.max(np.abs(samp.spacing - cont.spacing_ratio) / np.abs(cont.spacing_ratio))
        errors.append(max(err_p, err_e))
    # first order in the period: 10x faster, about 10x closer
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 2e-3
    assert errors[1] / errors[2] > 5


def test_sampled_stability_brackets_the_continuous_delay_margin_at_50_hz() -> None:
    # 50 Hz everywhere: the sampled loop's boundary is within a few percent of the exact
    # continuous margin (first order in the 0.02 s period), on both sides
    cfg = platform(_fast(50.0, 0.02))
    cont = stability(build(cfg)).delay_margin
    assert math.isfinite(cont)
    spec = spec_of(cfg)
    assert radius(spec.with_delay(0.95 * cont)) < 1.0
    assert radius(spec.with_delay(1.05 * cont)) > 1.0


def test_platform_sampled_block_in_the_report() -> None:
    cfg = platform()
    assert applies(cfg)
    rep = with_sampled(analyze(cfg))
    doc = rep.to_dict()["sampled"]
    assert doc["applies"] is True
    assert doc["internally_stable"] is True
    assert 0 < doc["spectral_radius"] < 1
    assert {"norm", "omega"} <= set(doc["vehicles"][0]["position_ratio"])
    assert doc["vehicles"][1]["continuous"]["spacing_ratio"]["name"] == "E2/E1"
    # 10 Hz beacons held while the own states are delayed by exactly Δ: the held
    # neighbour is 0.05 s older on average, a speed-proportional spacing offset that the
    # continuous model has not; at ω -> 0 E3/E2 -> 1.5 (vehicle 3 hears 1 and 2)
    e32 = doc["vehicles"][2]["spacing_ratio"]
    assert e32["omega"] == 0.0
    assert e32["norm"] == pytest.approx(1.5, rel=0.02)
    text = rep.render()
    assert "Sampled loop as simulated" in text


def test_no_rates_means_no_sampled_block() -> None:
    cfg = platform({"controller.rate": None, "comms.rate": None})
    assert not applies(cfg)
    doc = with_sampled(analyze(cfg)).to_dict()["sampled"]
    assert doc["applies"] is False


def test_law_with_dynamics_is_refused_in_one_line() -> None:
    cfg = platform({"controller": {"kind": "ploeg", "rate": 10.0}})
    doc = with_sampled(analyze(cfg)).to_dict()["sampled"]
    assert doc["applies"] is False
    assert "static law" in doc["reason"]
