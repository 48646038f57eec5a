"""Ploeg's CACC takes e_i and e_i' from the range sensor and only u_{i-1} over V2V
(Ploeg et al., IEEE ITSC 2011, sec. III and eq. 9), and its linearisation is the law's."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.config import parse
from platoonlab.control import PloegController
from platoonlab.control.params import PloegGains

N = 3
KP, KD, H, D = 0.2, 0.7, 0.8, 2.0


def law(
    v: np.ndarray, a: np.ndarray, u: np.ndarray, known: np.ndarray, gap: float, rate: float,
    mem0: float = 0.1, dt: float = 0.1,
) -> float:  # fmt: skip
    mem = np.array([mem0])
    out = PloegController.law(
        2, np.array([1], dtype=np.int64), np.zeros(N), v, a, u, known, gap, rate,
        np.full(N, H), np.full(N, D), np.zeros(N), np.array([KP, KD, H]), mem, dt,
    )  # fmt: skip
    return float(out)


def base() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    v = np.array([5.0, 4.0, 3.0])
    a = np.array([0.0, 0.5, 0.2])
    u = np.array([0.0, 0.3, 0.0])
    known = np.array([False, True, True])
    return v, a, u, known


def test_the_received_speed_is_not_used() -> None:
    # A stale or delayed v_{i-1} in the beacon must not change the command: e' is the radar's.
    v, a, u, known = base()
    ref = law(v, a, u, known, 7.0, 0.9)
    v2 = v.copy()
    v2[1] = 40.0
    assert law(v2, a, u, known, 7.0, 0.9) == ref
    assert law(v, a, u, known, 7.0, 1.9) != ref  # the range rate is


def test_the_received_command_is_the_feed_forward() -> None:
    v, a, u, known = base()
    ref = law(v, a, u, known, 7.0, 0.9)
    u2 = u.copy()
    u2[1] += 1.0
    assert law(v, a, u2, known, 7.0, 0.9) == pytest.approx(ref + 0.1 / H * 1.0)
    unknown = known.copy()
    unknown[1] = False  # nothing received: u_{i-1} = 0
    assert law(v, a, u, unknown, 7.0, 0.9) == pytest.approx(ref - 0.1 / H * 0.3)


def test_linearisation_is_the_law() -> None:
    # One Euler step u+ = u + dt/h (-u + rhs): d(u+)/d(input) = dt/h * coef of the input in
    # h s U = -U + rhs, i.e. the linearisation's constant coefficients (den = 1 + h s).
    cfg = parse(
        {
            "platoon": {"vehicles": N, "topology": "pf"},
            "vehicle": {"tau": 0.5},
            "spacing": {"headway": H, "standstill": D},
            "controller": {"kind": "ploeg", "kp": KP, "kd": KD},
            "leader": {"segments": [{"kind": "step", "start": 1.0, "value": 1.0}]},
            "sim": {"duration": 2.0, "dt": 0.01},
        }
    )
    lin = PloegController.linearize(PloegGains(kp=KP, kd=KD), cfg.vehicles[2], cfg)
    assert lin.den == (1.0, H)
    v, a, u, known = base()
    dt, eps = 0.1, 1e-3
    ref = law(v, a, u, known, 7.0, 0.9, dt=dt)

    def slope(**kw: float) -> float:
        vv, aa, uu = v.copy(), a.copy(), u.copy()
        gap, rate = 7.0 + kw.get("gap", 0.0), 0.9 + kw.get("rate", 0.0)
        vv[2] += kw.get("v", 0.0)
        aa[2] += kw.get("a", 0.0)
        uu[1] += kw.get("u", 0.0)
        return (law(vv, aa, uu, known, gap, rate, dt=dt) - ref) / eps / (dt / H)

    assert slope(gap=eps) == pytest.approx(lin.gap[0])
    assert slope(rate=eps) == pytest.approx(lin.gap_rate[0])
    assert slope(v=eps) == pytest.approx(lin.v[2][0])
    assert slope(a=eps) == pytest.approx(lin.a[2][0])
    assert slope(u=eps) == pytest.approx(lin.u[1][0])
    assert set(lin.v) == {2}  # no received speed
