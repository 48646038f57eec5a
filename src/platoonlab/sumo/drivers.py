"""Who computes the followers' commands in a co-simulation (registry :data:`DRIVERS`).

``platoonlab``: our laws (via :func:`platoonlab.step.pipeline.control_step`); every vehicle
gets its command as a CC fixed acceleration. ``plexe``: Plexe's own PLOEG or ACC inside
SUMO's CC model, with our controller's gains, for the cross-validation of
:mod:`platoonlab.sumo.crossval`. The leader always follows its profile.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from types import ModuleType

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.scenario import initial_state
from platoonlab.sumo import cc
from platoonlab.sumo.plexe import check_expressible, feed_lag

F = npt.NDArray[np.float64]


class Driver:
    """Who computes the followers' commands; the leader always follows its profile."""

    name = "platoonlab"
    u_lag = 0  # steps by which commands() reports the followers' commands late

    def __init__(self, config: Config) -> None:
        self.config = config
        self._held: set[str] = set()
        self._sent_u: dict[str, float] = {}  # the fixed acceleration each vehicle holds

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
        standstill into a minimal forward speed), like the native no-reverse rule. A
        command equal to the one ``vid`` already holds is not sent again (CC keeps its
        fixed acceleration until it is changed; one ``setParameter`` costs ~15 us)."""
        if v <= 0.0 and u <= 0.0:
            ls.vehicle.setSpeed(vid, 0.0)
            self._held.add(vid)
            self._sent_u.pop(vid, None)
            return
        if vid in self._held:
            ls.vehicle.setSpeed(vid, -1.0)  # back to the car-following model
            self._held.discard(vid)
        if self._sent_u.get(vid) != u:
            cc.set_fixed_acceleration(ls, vid, u)
            self._sent_u[vid] = u


class PlexeDriver(Driver):
    """Plexe's PLOEG or ACC inside SUMO's CC model computes every follower's command, with
    our controller's gains (``ploeg``: ``kp, kd``, h = the vehicle's headway; ``acc``:
    λ = kp h and 1/h = kv, Plexe's form ``-(1/h)(v - v_{i-1} + λ(h v + 2 - gap))``). The
    config must be one Plexe can run (:func:`platoonlab.sumo.plexe.check_expressible`).

    Feeding (PLOEG): at step ``k`` every follower gets its predecessor's ``ccsa`` record
    (speed, acceleration, controller acceleration) as read ``q = Δ/dt`` steps earlier,
    through ``ccpsa``; before the start (``k < q``) the record of a vehicle that had been
    cruising at its initial speed with zero command, as our channel assumes
    (:func:`platoonlab.step.stages.delayed_into`). PLOEG uses only the command of that
    record (the speed is its radar's); ACC needs no feeding."""

    name = "plexe"
    u_lag = 1  # Plexe reports the command of the previous step

    def __init__(self, config: Config) -> None:
        super().__init__(config)
        check_expressible(config)
        self.kind = config.controller_cls.kind
        self.lag = feed_lag(config)
        self._sent: deque[list[list[str]]] = deque(maxlen=self.lag + 1)
        self._u0 = 0.0  # the leader's command of the previous step [m/s^2]
        _p0, v0 = initial_state(config)
        self._before_start = [cc.cruise_record(float(x)) for x in v0]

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

    def commands(self, ls: ModuleType, ids: list[str], u: F, time: float) -> F:  # noqa: ARG002
        out = u.copy()
        records = [cc.vehicle_record(ls, vid) for vid in ids]
        for i in range(1, len(ids)):
            out[i] = float(records[i][cc.RECORD_U])
        # The leader broadcasts the command it was given, as in our channel; SUMO's record
        # holds the acceleration it realised (1 mm/s minimum speed, v >= 0 clip).
        records[0][cc.RECORD_U] = cc.sumo_number(self._u0)
        self._u0 = float(u[0])
        if self.kind == "ploeg":
            self._sent.append(records)
            full = len(self._sent) > self.lag
            for i, vid in enumerate(ids[1:], start=1):
                record = self._sent[0][i - 1] if full else self._before_start[i - 1]
                cc.feed_preceding(ls, vid, record)
        return out

    def actuate(self, ls: ModuleType, ids: list[str], u: F, v: F) -> None:
        self.hold(ls, ids[0], float(u[0]), float(v[0]))


DRIVERS: dict[str, Callable[[Config], Driver]] = {"platoonlab": Driver, "plexe": PlexeDriver}
"""Registry of drivers by name (:attr:`platoonlab.sumo.engine.SumoOptions.driver`)."""
