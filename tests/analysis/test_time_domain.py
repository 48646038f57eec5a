"""Frequency domain against time domain: the interconnection is the law of control/linear.py.

A sinusoidal leader drives a heterogeneous bidirectional-leader platoon simulated step by
step with the very law the simulator and the runtime use (``LinearController.law``), the
exact ZOH lag (``model.lag``) and a delay buffer. After the transient, each follower's
steady-state phasor must equal ``P_i(jω)/P_0(jω)`` from the interconnection. This checks
the sign of the law, the desired-distance terms δ_ij ahead and behind, the replacement of
unreceived intermediate speeds by the own speed, and the delay of the own states.
"""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import Config, parse
from platoonlab.control.linear import LinearController
from platoonlab.model.lag import lag_step, zoh_coefficients

DT = 0.002  # [s]
PERIOD = 8.0  # leader period [s]; a multiple of DT
OMEGA = 2 * np.pi / PERIOD  # [rad/s]
AMPLITUDE = 0.5  # [m]


def simulate_phasors(cfg: Config, duration: float, periods: int) -> np.ndarray:
    n = cfg.n
    own_delayed = cfg.controller.delay_own_state
    lag = round(cfg.delay / DT)
    assert abs(lag * DT - cfg.delay) < 1e-12
    steps = round(duration / DT)
    tau = np.array([v.tau for v in cfg.vehicles])
    co = zoh_coefficients(tau, DT)
    params = [LinearController.pack(v.gains, v, cfg) for v in cfg.vehicles]
    headway = np.array([v.headway for v in cfg.vehicles])
    standstill = np.array([v.standstill for v in cfg.vehicles])
    length = np.array([v.length for v in cfg.vehicles])
    nbrs = [np.array(cfg.topology.neighbors[i], dtype=np.int64) for i in range(n)]
    # Start at the standstill equilibrium: gaps equal d_i, everything at rest.
    p = np.zeros(n)
    for i in range(1, n):
        p[i] = p[i - 1] - standstill[i] - length[i - 1]
    v = np.zeros(n)
    a = np.zeros(n)
    hist = np.zeros((steps + 1, 3, n))
    u_last = np.zeros(n)
    tail = round(periods * PERIOD / DT)
    acc = np.zeros(n, dtype=complex)
    t_all = np.arange(steps + 1) * DT
    for k in range(steps + 1):
        t = t_all[k]
        p[0] = AMPLITUDE * np.sin(OMEGA * t)
        v[0] = AMPLITUDE * OMEGA * np.cos(OMEGA * t)
        a[0] = -AMPLITUDE * OMEGA**2 * np.sin(OMEGA * t)
        hist[k] = (p, v, a)
        if k >= steps - tail + 1:
            acc += p * np.exp(-1j * OMEGA * t)
        if k == steps:
            break
        dp, dv, da = hist[max(k - lag, 0)]  # the neighbours' states, delayed by Δ
        u = np.zeros(n)
        known = np.zeros(n, dtype=np.bool_)
        for i in range(1, n):
            known[:] = False
            known[i] = True
            known[nbrs[i]] = True
            vp, vv, va = dp.copy(), dv.copy(), da.copy()
            if not own_delayed:  # controller.delay_own_state = false
                vp[i], vv[i], va[i] = p[i], v[i], a[i]
            u[i] = LinearController.law(
                i,
                nbrs[i],
                vp,
                vv,
                va,
                u_last,
                known,
                np.nan,
                np.nan,
                headway,
                standstill,
                length,
                params[i],
                np.zeros(0),
                DT,
            )
        for i in range(1, n):
            p[i], v[i], a[i] = lag_step(
                p[i],
                v[i],
                a[i],
                u[i],
                co.a_a[i],
                co.a_u[i],
                co.v_a[i],
                co.v_u[i],
                co.p_v[i],
                co.p_a[i],
                co.p_u[i],
            )
        u_last = u
    return acc / acc[0]


@pytest.mark.parametrize("own_delayed", [True, False])
def test_steady_state_phasors_match_the_interconnection(own_delayed: bool) -> None:
    cfg = parse(
        {
            "platoon": {"vehicles": 4, "topology": "bdl"},
            "vehicle": {"tau": 0.5, "length": 0.4},
            "spacing": {"headway": 0.6, "standstill": 1.0},
            "controller": {
                "kind": "linear",
                "kp": 0.6,
                "kv": 1.2,
                "ka": 0.3,
                "delay_own_state": own_delayed,
            },
            "comms": {"delay": 0.1},
            "sim": {"duration": 1.0, "dt": 0.01},
            "vehicles": [{"index": 2, "tau": 0.8, "kp": 0.4, "headway": 0.9}],
        }
    )
    ic = ic_.build(cfg)
    st = stability(ic)
    assert st.stable
    expected = ic.positions(np.array([OMEGA]))[0]
    measured = simulate_phasors(cfg, duration=96.0, periods=4)[1:]
    # ZOH adds ~DT/2 of delay: a phase error of ω DT / 2 ~ 8e-4 rad.
    np.testing.assert_allclose(measured, expected, rtol=2e-3, atol=0)
    # The comparison can fail: the response without the delay differs by more.
    undelayed = ic_.build(cfg.replace({"comms.delay": 0.0})).positions(np.array([OMEGA]))[0]
    assert np.max(np.abs(undelayed - expected) / np.abs(expected)) > 2e-2
