"""Time domain against frequency domain: a sinusoidal leader, steady-state amplitude ratios
of the accelerations a_i / a_0 against |P_i / P_0 (jω)| of the exact analysis."""

from __future__ import annotations

import numpy as np
import pytest
from simcases import make

from platoonlab.analysis.frequency import h_l
from platoonlab.analysis.interconnection import frequency_response
from platoonlab.sim import simulate

# Cruise at 10 m/s so that no vehicle stops during the oscillation.
CRUISE = 10.0
N = 4


def steady_amplitude(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the ω component of x by least squares on sin, cos and a constant."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def measured_ratios(omega: float, updates: dict[str, object]) -> np.ndarray:
    periods = 6
    settle = 150.0  # s: the slowest closed-loop mode of the paper's gains decays in ~10 s
    duration = settle + periods * 2 * np.pi / omega
    cfg = make(
        {
            "sim.duration": float(np.ceil(duration)),
            "sim.initial": {"speeds": [CRUISE] * N},
            "vehicle.allow_reverse": True,
            **updates,
        },
        segments=[{"kind": "sine", "start": 0.0, "amplitude": 0.05, "omega": omega}],
    )
    res = simulate(cfg)
    late = res.t >= res.t[-1] - periods * 2 * np.pi / omega
    amps = [steady_amplitude(res.t[late], res.a[late, i], omega) for i in range(N)]
    return np.array(amps[1:]) / amps[0], cfg


@pytest.mark.parametrize("omega", [0.3, 1.0, 2.5])
@pytest.mark.parametrize(
    "updates",
    [{}, {"comms.delay": 0.137}, {"controller.delay_own_state": False, "comms.delay": 0.2}],
    ids=["paper", "delay-off-grid", "own-undelayed"],
)
def test_amplitude_ratios_match_exact_analysis_within_2_percent(
    omega: float, updates: dict[str, object]
) -> None:
    ratios, cfg = measured_ratios(omega, updates)
    exact = np.abs(frequency_response(cfg, [omega]).positions[0])
    np.testing.assert_allclose(ratios, exact, rtol=0.02)


def test_closed_form_mpf_chain_agrees_with_time_domain() -> None:
    # eq. transfer_function_H: for vehicles with r_i = r = 2, P_i = H_1 P_{i-1} + H_2 P_{i-2};
    # vehicle 1 (r_1 = 1) follows P_1 = H_1^{(r=1)} P_0.
    omega = 1.0
    ratios, _cfg = measured_ratios(omega, {})
    g = {"tau": 0.9, "kp": 0.1, "kv": 0.61, "ka": 0.41, "h": 0.78, "delay": 0.05}
    p = [1.0 + 0j, complex(h_l(omega, r=1, l=1, **g))]
    h1, h2 = complex(h_l(omega, r=2, l=1, **g)), complex(h_l(omega, r=2, l=2, **g))
    for _ in range(2, N):
        p.append(h1 * p[-1] + h2 * p[-2])
    np.testing.assert_allclose(ratios, np.abs(p[1:]), rtol=0.02)
