"""Who computes the followers' commands in a co-simulation (registry :data:`DRIVERS`).

``platoonlab``: our laws (via :func:`platoonlab.step.pipeline.control_step`); every vehicle
gets its command as a CC fixed acceleration. ``plexe``: Plexe's own PLOEG or ACC inside
SUMO's CC model, with our controller's gains, for the cross-validation of
:mod:`platoonlab.sumo.crossval`. The leader always follows its profile.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from types import ModuleType

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.errors import SimulationError
from platoonlab.sumo import cc

F = npt.NDArray[np.float64]


class Driver:
    """Who computes the followers' commands; the leader always follows its profile."""

    name = "platoonlab"
    u_lag = 0  # steps by which commands() reports the followers' commands late

    def __init__(self, config: Config) -> None:
        self.config = config
        self._held: set[str] = set()

    def vtype_extra(self, i: int) -> dict[str, float]:  # noqa: ARG002
        """Extra CC attributes of vehicle ``i``'s vType."""
        return {}

    def plexe_controller(self, i: int) -> str:  # noqa: ARG002
        """The Plexe controller active in vehicle ``i`` (overridden by a fixed acceleration)."""
        return "acc"

    def start(self, ls: ModuleType, ids: list[str]) -> None:
        """Once, after insertion."""

    def commands(self, ls: ModuleType, ids: list[str], u: F, time: float) -> F:  # noqa: ARG002
        """The commands of step k as recorded [m/s^2]."""
        return u.copy()

    def actuate(self, ls: ModuleType, ids: list[str], u: F, v: F) -> None:
        """Hand the commands to SUMO before it advances (``v`` the speeds [m/s])."""
        for i, vid in enumerate(ids):
            self.hold(ls, vid, float(u[i]), float(v[i]))

    def hold(self, ls: ModuleType, vid: str, u: float, v: float) -> None:
        """Command ``u`` [m/s^2] to ``vid``; a vehicle at rest commanded ``u <= 0`` is held
        at rest (SUMO's CC model would otherwise creep off at 0.1 m/s^2, as it turns the
        standstill into a minimal forward speed), like the native no-reverse rule."""
        if v <= 0.0 and u <= 0.0:
            ls.vehicle.setSpeed(vid, 0.0)
            self._held.add(vid)
            return
        if vid in self._held:
            ls.vehicle.setSpeed(vid, -1.0)  # back to the car-following model
            self._held.discard(vid)
        cc.set_fixed_acceleration(ls, vid, u)


class PlexeDriver(Driver):
    """Plexe's PLOEG or ACC inside SUMO's CC model computes every follower's command, with
    our controller's gains (``ploeg``: ``kp, kd``, h = the vehicle's headway; ``acc``:
    λ = kp h and 1/h = kv, Plexe's form ``-(1/h)(v - v_{i-1} + λ(h v + 2 - gap))``). Plexe's
    laws hard-code a standstill gap of 2 m, so the config must use ``spacing.standstill = 2``.
    PLOEG gets its predecessor's speed, acceleration and command every step (no delay)."""

    name = "plexe"
    u_lag = 1  # Plexe reports the command of the previous step

    def __init__(self, config: Config) -> None:
        super().__init__(config)
        kind = config.controller_cls.kind
        if kind not in ("ploeg", "acc"):
            raise SimulationError(
                f"controller.kind: the plexe driver runs 'ploeg' or 'acc', got {kind!r}"
            )
        self.kind = kind
        for veh in config.vehicles[1:]:
            if abs(veh.standstill - cc.PLEXE_STANDSTILL) > 1e-12:
                raise SimulationError(
                    f"spacing.standstill: Plexe's {kind} uses {cc.PLEXE_STANDSTILL:g} m,"
                    f" got {veh.standstill:g} (vehicle {veh.index})"
                )
            if kind == "acc":
                g = veh.gains
                h = g.headway if g.headway is not None else veh.headway  # type: ignore[attr-defined]
                if h <= 0 or abs(g.kv * h - 1.0) > 1e-9:  # type: ignore[attr-defined]
                    raise SimulationError(
                        f"controller.kv: Plexe's ACC has kv = 1/h = {1 / h if h else math.inf:g},"
                        f" got {g.kv:g} (vehicle {veh.index})"  # type: ignore[attr-defined]
                    )

    def _headway(self, i: int) -> float:
        veh = self.config.vehicles[i]
        h = getattr(veh.gains, "headway", None)
        return float(veh.headway if h is None else h)

    def vtype_extra(self, i: int) -> dict[str, float]:
        veh = self.config.vehicles[i]
        if self.kind == "acc":
            return {"lambda": float(veh.gains.kp) * self._headway(i)}  # type: ignore[attr-defined]
        return {
            "ploegH": veh.headway,
            "ploegKp": float(veh.gains.kp),  # type: ignore[attr-defined]
            "ploegKd": float(veh.gains.kd),  # type: ignore[attr-defined]
        }

    def plexe_controller(self, i: int) -> str:
        return "acc" if i == 0 else self.kind

    def start(self, ls: ModuleType, ids: list[str]) -> None:
        for i, vid in enumerate(ids[1:], start=1):
            if self.kind == "acc":
                cc.set_param(ls, vid, cc.ACC_HEADWAY, self._headway(i))
            else:
                cc.set_param(ls, vid, cc.USE_CONTROLLER_ACCELERATION, 1)

    def commands(self, ls: ModuleType, ids: list[str], u: F, time: float) -> F:
        out = u.copy()
        for i, vid in enumerate(ids[1:], start=1):
            out[i] = cc.get_param(ls, vid, cc.SPEED_AND_ACCELERATION)[2]
            if self.kind == "ploeg":
                cc.feed_preceding(ls, vid, ids[i - 1], time)
        return out

    def actuate(self, ls: ModuleType, ids: list[str], u: F, v: F) -> None:
        self.hold(ls, ids[0], float(u[0]), float(v[0]))


DRIVERS: dict[str, Callable[[Config], Driver]] = {"platoonlab": Driver, "plexe": PlexeDriver}
"""Registry of drivers by name (:attr:`platoonlab.sumo.engine.SumoOptions.driver`)."""
