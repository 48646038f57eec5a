"""The sampled analysis predicts the simulator (slow: compiles and runs the engine).

Source of every reference value: :func:`platoonlab.sim.simulate` on the paper's platform
made linear (tests/analysis/sampled_cases.py), the system the lifted model writes out.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.sampled import gain_margins, radius
from platoonlab.analysis.sampled_model import lift, spec_of
from platoonlab.sim import simulate

pytestmark = pytest.mark.slow


def steady_amplitude(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the ω component of x by least squares on sin, cos and a constant."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


# Five frequencies up to half the hyperperiod's Nyquist frequency (π / 0.1 s / 2 = 15.7 rad/s).
OMEGAS = (
    0.2,
    0.6,
    1.5,
    5.0,
    pytest.param(
        15.0,
        marks=pytest.mark.xfail(
            strict=True,
            reason="the analysis takes the forcing-frequency component on its 0.02 s base"
            " grid, where the low level's stair harmonics at ω ± 2π/0.02 fold onto ω; on the"
            " simulator's 0.01 s grid they do not: 4 % on vehicle 3's small P3/P2 = 0.07 here",
        ),
    ),
)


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


def _growth(cfg_updates: dict[str, object], rho: float) -> float:
    """max |e| over the last fifth of a run against the fifth before it (a run long
    enough for rho^(periods) to be far from 1), after a short leader step."""
    hyper = 0.1  # [s]
    periods = min(40_000, max(2_000, math.ceil(8.0 / max(abs(math.log(rho)), 1e-6))))
    cfg = platform(
        {"sim.duration": periods * hyper, **cfg_updates},
        segments=[{"kind": "step", "start": 1.0, "end": 2.0, "value": 0.1}],
    )
    res = simulate(cfg)
    e = np.abs(res.spacing_error[:, 1:]).max(axis=1)
    n = e.size
    return float(e[4 * n // 5 :].max() / e[3 * n // 5 : 4 * n // 5].max())


@pytest.mark.xfail(
    strict=True,
    reason="OPEN (issue 16): at 0.99 g* (rho = 0.995) the simulator grows 184x; at 0.99 Δ*"
    " (rho = 0.9994) it grows 1.13x: the analysis and the kernel disagree near the boundary",
)
def test_gain_boundary_agrees_with_the_simulator_within_1_percent() -> None:
    spec = spec_of(platform())
    _, g_star = gain_margins(spec)
    base = {"kp": 0.1, "kv": 0.61, "ka": 0.41}
    for factor, grows in ((0.99, False), (1.01, True)):
        g = g_star * factor
        rho = radius(spec.with_gain(g))
        assert (rho > 1) is grows
        growth = _growth({f"controller.{k}": v * g for k, v in base.items()}, rho)
        assert (growth > 1.0) is grows, (factor, rho, growth)


@pytest.mark.xfail(
    strict=True,
    reason="OPEN (issue 16): at 0.99 g* (rho = 0.995) the simulator grows 184x; at 0.99 Δ*"
    " (rho = 0.9994) it grows 1.13x: the analysis and the kernel disagree near the boundary",
)
def test_delay_boundary_agrees_with_the_simulator_within_1_percent() -> None:
    from platoonlab.analysis.sampled import delay_margin

    spec = spec_of(platform())
    d_star, _ = delay_margin(spec, 2.5)
    assert math.isfinite(d_star)
    for factor, grows in ((0.99, False), (1.01, True)):
        d = d_star * factor
        rho = radius(spec.with_delay(d))
        assert (rho > 1) is grows
        growth = _growth({"comms.delay": d}, rho)
        assert (growth > 1.0) is grows, (factor, rho, growth)
