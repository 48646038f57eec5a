"""The sampled analysis predicts the simulator (slow: compiles and runs the engine).

Source of every reference value: :func:`platoonlab.sim.simulate` on the paper's platform
made linear (tests/analysis/sampled_cases.py), the system the lifted model writes out.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.sampled import delay_margin, gain_margins, radius
from platoonlab.analysis.sampled_model import lift, spec_of
from platoonlab.sim import simulate
from platoonlab.step import stages

pytestmark = pytest.mark.slow


def steady_amplitude(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the ω component of x by least squares on sin, cos and a constant."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


# Five frequencies up to half the hyperperiod's Nyquist frequency (π / 0.1 s / 2 = 15.7 rad/s).
OMEGAS = (0.2, 0.6, 1.5, 5.0, 15.0)


@pytest.mark.parametrize("omega", OMEGAS)
def test_sampled_ratios_match_steady_sinusoids_within_1_percent(omega: float) -> None:
    periods = max(6, math.ceil(omega * 20.0 / (2 * math.pi)))
    settle = 300.0  # s: the slowest mode (spectral radius 0.98 per 0.1 s) decays in ~5 s
    window = periods * 2 * math.pi / omega
    cfg = platform(
        {"sim.duration": float(math.ceil(settle + window))},
        segments=[{"kind": "sine", "start": 0.0, "amplitude": 0.05, "omega": omega}],
    )
    res = simulate(cfg)
    late = res.t >= res.t[-1] - window
    amps = np.array([steady_amplitude(res.t[late], res.v[late, i], omega) for i in range(cfg.n)])
    measured = amps[1:] / amps[:-1]
    predicted = np.abs(sr.ratios(sr.Harmonic.of(lift(spec_of(cfg))), [omega]).position[0])
    np.testing.assert_allclose(measured, predicted, rtol=0.01)


# The boundary checks. Two things made the first version of these checks disagree with the
# analysis, neither of them in the analysis (issue 16; numbers from runs of this config):
# 1. The simulator's tick clocks accumulated ``next_t += period`` in floating point: at
#    dt = 0.01 s the 50 Hz low-level tick slipped one dt step behind the controller tick at
#    t = 163.88 s (0.1 s ticks at 345.5 s), which added 10 ms to the command path; at 0.99
#    g* (rho = 0.995) the run decayed as rho^t until then (|u_3| 85 -> 1.2 m/s^2 over 0-160
#    s, 0.996 per 0.1 s) and grew ~230x per 10 s after. Fixed (stages.next_tick computes
#    the tick from its index; tests/sim/test_ticks.py); the check below keeps it so.
# 2. In the paper's MPF (r = 2) vehicles 2 and 3 have the same local loop; the loop is
#    block-triangular, so that repeated mode couples into a t rho^t response, which grows
#    for t < T_H / |ln rho| (170 s at 0.99 Δ*, rho = 0.9994): four vehicles grew 1.12x there.
#    Three vehicles have the same margins (the block-triangular loop's modes are each
#    vehicle's) and one copy of the critical mode.
# The growth metric is the transient alone: e(t) - e(t - T_H) removes the T_H-periodic
# steady state (the speed-proportional spacing offset of the delayed law) exactly.
HYPER = 0.1  # T_H of the platform [s]
DURATION = 150.0  # [s]
THREE = {"platoon.vehicles": 3, "sim.initial": {"speeds": [10.0] * 3}}
GAINS = {"kp": 0.1, "kv": 0.61, "ka": 0.41}  # table two_pf_parameters


def first_slip(period: float, dt: float, span: float) -> float:
    """First time [s] the simulator's tick clock of ``period`` (stages.due, run as Python)
    misses the exact tick ``n period`` of the analysis; inf when none within ``span``."""
    due = stages.due.py_func
    every = round(period / dt)
    nxt = 0.0
    for k in range(math.ceil(span / dt) + 1):
        tick, nxt = due(k * dt, nxt, period, dt)
        if tick != (k % every == 0):
            return k * dt
    return math.inf


def transient_growth(cfg_updates: dict[str, object]) -> float:
    """max |e(t) - e(t - T_H)| over the followers in the last fifth of a run against the
    fifth before it, after a short leader step (>1: the transient grows)."""
    cfg = platform(
        {"sim.duration": DURATION, "sim.stop_on_collision": False, **THREE, **cfg_updates},
        segments=[{"kind": "step", "start": 1.0, "end": 2.0, "value": 0.1}],
    )
    res = simulate(cfg)
    lag = round(HYPER / cfg.sim.dt)
    e = res.spacing_error[:, 1:]
    d = np.abs(e[lag:] - e[:-lag]).max(axis=1)
    n = d.size
    return float(d[4 * n // 5 :].max() / d[3 * n // 5 : 4 * n // 5].max())


def simulated_boundary(grows: Callable[[float], bool], lo: float, hi: float) -> float:
    """Bisect the factor at which the simulated transient starts to grow to 0.1 %."""
    assert not grows(lo)
    assert grows(hi)
    while hi - lo > 1e-3:
        mid = 0.5 * (lo + hi)
        if grows(mid):
            hi = mid
        else:
            lo = mid
    return 0.5 * (lo + hi)


def test_runs_end_before_the_simulators_ticks_slip() -> None:
    cfg = platform()
    for period in (1.0 / cfg.lowlevel.rate, 1.0 / (cfg.controller.rate or 1.0)):
        assert first_slip(period, cfg.sim.dt, 2 * DURATION) > DURATION


def test_gain_boundary_agrees_with_the_simulator_within_1_percent() -> None:
    spec = spec_of(platform(THREE))
    _, g_star = gain_margins(spec)
    assert radius(spec.with_gain(0.99 * g_star)) < 1 < radius(spec.with_gain(1.01 * g_star))

    def grows(f: float) -> bool:
        g = f * g_star
        return transient_growth({f"controller.{k}": v * g for k, v in GAINS.items()}) > 1.0

    f_sim = simulated_boundary(grows, 0.95, 1.05)
    assert abs(f_sim - 1.0) < 0.01, (g_star, f_sim)


def test_delay_boundary_agrees_with_the_simulator_within_1_percent() -> None:
    spec = spec_of(platform(THREE))
    d_star, _ = delay_margin(spec, 2.5)
    assert math.isfinite(d_star)
    assert radius(spec.with_delay(0.99 * d_star)) < 1 < radius(spec.with_delay(1.01 * d_star))

    def grows(f: float) -> bool:
        return transient_growth({"comms.delay": f * d_star}) > 1.0

    f_sim = simulated_boundary(grows, 0.95, 1.05)
    assert abs(f_sim - 1.0) < 0.01, (d_star, f_sim)
