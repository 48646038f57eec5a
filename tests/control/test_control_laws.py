"""The ACC and Ploeg laws: closed-form values, callable from Python, and in closed loop."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))

from simcases import make, paper_data

from platoonlab.config import parse
from platoonlab.control import AccController, LinearController, PloegController
from platoonlab.control.base import believed_tau, pack_vehicles
from platoonlab.control.params import AccGains, PloegGains
from platoonlab.errors import ConfigError
from platoonlab.sim import simulate

N = 3


def view() -> dict[str, object]:
    return {
        "nbrs": np.array([1], dtype=np.int64),
        "p": np.array([20.0, 10.0, 0.0]),
        "v": np.array([5.0, 4.0, 3.0]),
        "a": np.array([0.0, 0.5, 0.2]),
        "u": np.array([0.0, 0.3, 0.0]),
        "known": np.array([False, True, True]),
        "headway": np.full(N, 0.8),
        "standstill": np.full(N, 2.0),
        "length": np.zeros(N),
    }


def call(
    law: object, params: np.ndarray, gap: float, gap_rate: float, mem: np.ndarray, dt: float = 0.1
) -> float:
    w = view()
    return float(
        law(
            2,
            w["nbrs"],
            w["p"],
            w["v"],
            w["a"],
            w["u"],
            w["known"],
            gap,
            gap_rate,  # type: ignore[operator]
            w["headway"],
            w["standstill"],
            w["length"],
            params,
            mem,
            dt,
        )
    )


def test_acc_law_is_the_cth_acc() -> None:
    # u = kp (gap - h v - d) + kv gap_rate (Rajamani 2012, §5.3)
    params = AccController.pack(AccGains(kp=0.2, kv=0.7), make().vehicles[2], make())
    assert params[2] == 0.78  # headway default: spacing.headway
    got = call(AccController.law, params, gap=7.0, gap_rate=1.0, mem=np.zeros(1))
    assert got == pytest.approx(0.2 * (7.0 - 0.78 * 3.0 - 2.0) + 0.7 * 1.0)


def test_ploeg_law_integrates_its_state() -> None:
    # h u' = -u + kp e + kd e' + u_{i-1}, e = gap - (h v + d), e' = gap_rate - h a
    # (Ploeg et al. 2011, eq. 9, e and e' from the radar); one forward-Euler step of dt.
    params = np.array([0.2, 0.7, 0.8])
    mem = np.array([0.1])
    got = call(PloegController.law, params, gap=7.0, gap_rate=0.9, mem=mem, dt=0.1)
    e = 7.0 - (0.8 * 3.0 + 2.0)
    e_rate = 0.9 - 0.8 * 0.2
    expected = 0.1 + 0.1 / 0.8 * (-0.1 + 0.2 * e + 0.7 * e_rate + 0.3)
    assert got == pytest.approx(expected)
    assert mem[0] == got


def test_ploeg_needs_positive_headway() -> None:
    cfg = make({"spacing.headway": 0.0})
    with pytest.raises(ConfigError, match=r"spacing\.headway"):
        PloegController.pack(PloegGains(), cfg.vehicles[1], cfg)


@pytest.mark.parametrize("kind", ["ploeg", "acc"])
def test_predecessor_controllers_track_the_paper_scenario(kind: str) -> None:
    data = paper_data()
    data["controller"] = {"kind": kind, "kp": 0.2, ("kd" if kind == "ploeg" else "kv"): 0.7}
    data["platoon"] = {"vehicles": 6, "topology": "pf"}
    data["sim"]["stop_on_collision"] = False
    res = simulate(parse(data))
    assert not res.collisions
    emax = [m["max_abs_spacing_error"] for m in res.vehicle_metrics[1:]]
    assert max(emax) < 1.0
    assert np.all(res.v >= 0.0)
    assert res.v[-1, 0] == 0.0


def test_cacc_beats_acc_on_spacing_errors() -> None:
    # Ploeg et al. 2011: the predecessor's command feed-forward lets CACC keep the same
    # headway with smaller errors than ACC.
    errors = {}
    for kind, gain in (("ploeg", "kd"), ("acc", "kv")):
        data = paper_data()
        data["controller"] = {"kind": kind, "kp": 0.2, gain: 0.7}
        data["platoon"] = {"vehicles": 6, "topology": "pf"}
        errors[kind] = max(
            m["max_abs_spacing_error"] for m in simulate(parse(data)).vehicle_metrics[1:]
        )
    assert errors["ploeg"] < errors["acc"]


def test_believed_tau_and_pack_vehicles() -> None:
    cfg = make({"controller.assumed_tau": 0.5})
    assert believed_tau(cfg.vehicles[1], cfg) == 0.5
    assert believed_tau(make().vehicles[1], make()) == 0.9
    rows = pack_vehicles(LinearController, None, cfg)
    np.testing.assert_array_equal(rows, np.tile([0.1, 0.61, 0.41], (4, 1)))
    fb = pack_vehicles(AccController, cfg.fallback_gains, cfg)
    assert fb.shape == (4, 3)
    assert np.all(fb[:, 2] == 0.78)
