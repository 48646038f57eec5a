"""Facts about SUMO's CC model that the co-simulation relies on, checked on the installed
SUMO (MSCFModel_CC.cpp, FirstOrderLagModel.cpp)."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from platoonlab.config import VehicleParams
from platoonlab.control.params import AccGains
from platoonlab.sumo import cc
from platoonlab.sumo.backend import session
from platoonlab.sumo.network import straight_road
from platoonlab.sumo.routes import ROUTE_ID, write_routes

DT = 0.01  # [s]
TAU = 0.5  # [s]


def _vehicle(tau: float = TAU) -> VehicleParams:
    return VehicleParams(
        index=0, tau=tau, length=4.0, headway=1.0, standstill=2.0, gains=AccGains(),
        accel_limits=None, max_speed=None, allow_reverse=False,
    )  # fmt: skip


@pytest.fixture
def one_car(tmp_path: Path) -> Iterator[ModuleType]:
    """One CC vehicle cruising at 10 m/s, armed as the co-simulation arms it."""
    net = straight_road(tmp_path, 2000.0)
    routes = write_routes(tmp_path / "r.rou.xml", [cc.vtype("t", _vehicle(), 1, {})], net.route)
    args = ["-n", str(net.file), "-r", str(routes), "--step-length", str(DT),
            "--no-step-log", "true", "--error-log", str(tmp_path / "e.log")]  # fmt: skip
    with session(args) as ls:
        ls.vehicle.add("car", ROUTE_ID, typeID="t", departPos="50", departSpeed="10")
        ls.simulationStep()
        cc.arm(ls, "car", _vehicle())
        yield ls


def _accelerations(ls: ModuleType, steps: int) -> np.ndarray:
    out = []
    for _ in range(steps):
        ls.simulationStep()
        out.append(ls.vehicle.getAcceleration("car"))
    return np.array(out)


def test_fixed_acceleration_goes_through_the_backward_euler_lag(one_car: ModuleType) -> None:
    # FirstOrderLagModel: a_{k+1} = α u + (1 - α) a_k, α = dt / (τ + dt), so a step of u
    # from a_0 = 0 gives a_k = u (1 - (1 - α)^k) in closed form.
    cc.set_fixed_acceleration(one_car, "car", 1.0)
    a = _accelerations(one_car, 100)
    alpha = DT / (TAU + DT)
    k = np.arange(1, 101)
    np.testing.assert_allclose(a, 1.0 - (1.0 - alpha) ** k, rtol=1e-9)
    # and it is not the exact ZOH lag 1 - exp(-k dt / τ) (that differs by ~dt/(2τ) relative)
    assert abs(a[0] - (1.0 - np.exp(-DT / TAU))) > 1e-4


def test_parameters_without_the_prefix_do_nothing(one_car: ModuleType) -> None:
    # The pitfall the co-simulation avoids: without the "carFollowModel." prefix the new
    # command is stored as a generic parameter and the car keeps its command of 0.
    cc.set_fixed_acceleration(one_car, "car", 0.0)
    one_car.vehicle.setParameter("car", cc.FIXED_ACCELERATION, "1:1.0")
    assert np.allclose(_accelerations(one_car, 10), 0.0)


def test_tau_is_tauengine_not_carfollowmodel_tau(one_car: ModuleType) -> None:
    # "carFollowModel.tau" is accepted silently and leaves the engine lag unchanged.
    one_car.vehicle.setParameter("car", "carFollowModel.tau", "2.0")
    cc.set_fixed_acceleration(one_car, "car", 1.0)
    a = _accelerations(one_car, 1)
    assert a[0] == pytest.approx(DT / (TAU + DT), rel=1e-9)


def test_driver_mode_ignores_the_fixed_acceleration(one_car: ModuleType) -> None:
    # activeController = DRIVER hands the car to Krauss: a fixed acceleration needs ACC on.
    cc.set_param(one_car, "car", cc.ACTIVE_CONTROLLER, cc.CONTROLLERS["driver"])
    cc.set_fixed_acceleration(one_car, "car", -1.0)
    a = _accelerations(one_car, 5)
    assert np.all(a >= 0.0)
