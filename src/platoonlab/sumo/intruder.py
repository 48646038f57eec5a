"""The cut-in intruder of a ``[[maneuvers]] kind = "cut_in"`` as a SUMO vehicle.

SUMO moves it and changes its lanes; its script is the native engine's
(:mod:`platoonlab.maneuver.traffic`, times of :class:`platoonlab.maneuver.plan.Intruder`):

* at ``start`` [s] it is on lane 1 beside the gap in front of follower ``F``, centred in
  that gap (front bumper at ``p_F + g/2 + L/2``, ``g = p_j - L_j - p_F`` with ``j`` the
  nearest slot ahead on lane 0,
  :func:`platoonlab.maneuver.traffic.spawn`), at ``F``'s speed with zero acceleration;
* at ``enter = start + lane_change`` it is on lane 0 (the lane change ends there: SUMO's
  lane change is instantaneous and is requested one step before, so that from ``enter`` on
  SUMO's range sensors of the platoon see it: the native engine's "physics lane");
* on lane 0 it commands ``accel`` [m/s^2] for ``brake`` [s], then 0
  (:func:`platoonlab.maneuver.traffic.command`); with ``stay`` it is back on lane 1 at
  ``exit = enter + stay + lane_change`` and drives on there.

Its plant is the follower's lag ``tau a' + a = u`` as in the native engine: it is a vehicle
of SUMO's ``CC`` model with ``F``'s parameters and its own length, driven by the scripted
command as a fixed acceleration (:mod:`platoonlab.sumo.cc`, the platoon's own actuator), so
it departs from the native intruder exactly as the platoon's plants do.

It is inserted one step before ``start`` (SUMO inserts a vehicle during the next step, at
rest in that step, exactly at ``departPos``), at the place ``F`` reaches at ``start``
predicted to second order (``p + v dt + a dt^2 / 2``; the error is the change of ``a`` over
one step times ``dt^2 / 2``, below 1e-5 m for any lag here), since teleporting it there
(``moveTo``) would drive it through the vehicles it passes and SUMO reports that as a
collision. Its position in the platoon's frame is then its placement plus its odometer.
The intruder never communicates.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import VehicleParams
from platoonlab.errors import SimulationError
from platoonlab.maneuver import traffic
from platoonlab.maneuver.plan import Intruder as IntruderScript
from platoonlab.sumo import cc
from platoonlab.sumo.routes import ROUTE_ID

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def vtype(type_id: str, follower: VehicleParams, length: float) -> dict[str, str]:
    """The intruder's ``<vType>``: the follower's ``CC`` vehicle with the intruder's
    ``length`` [m] (two lanes)."""
    return cc.vtype(type_id, dataclasses.replace(follower, length=length), 2, {})


Hold = Callable[[ModuleType, str, float, float], None]
"""How a command reaches a SUMO vehicle: ``hold(ls, id, u, v)``
(:meth:`platoonlab.sumo.drivers.Driver.hold`)."""


@dataclass
class Intruder:
    """The SUMO side of one :class:`IntruderScript`: its id ``sid``, the follower's
    ``vehicle`` parameters (its plant), its state in the platoon's frame (front bumper
    ``p`` [m], ``v`` [m/s], ``a`` [m/s^2], ``lane``; NaN and
    :data:`~platoonlab.maneuver.traffic.ABSENT` before it appears) and its trace
    ``(k, p, v, lane)`` per step from ``start``."""

    script: IntruderScript
    sid: str
    vehicle: VehicleParams
    p: float = math.nan
    v: float = math.nan
    a: float = 0.0
    lane: int = traffic.ABSENT
    _odo0: float = 0.0
    trace: list[tuple[int, float, float, int]] = field(default_factory=list)

    @property
    def present(self) -> bool:
        """Is it on the road (from its start)?"""
        return self.lane != traffic.ABSENT

    def before_step(
        self, ls: ModuleType, k: int, dt: float, ref: tuple[str, F, F, F, F, I64], hold: Hold
    ) -> None:
        """At step ``k`` (before SUMO advances to ``k + 1``): insert, command, change lanes.
        ``ref`` is ``(sumo id of F, p, v, a, length, lanes)`` of the platoon (N,) at
        ``t_k``."""
        s = self.script
        if k == round(s.start / dt) - 1:
            self._insert(ls, dt, ref)
            return
        if not self.present:
            return
        hold(ls, self.sid, traffic.command(s, k * dt, 0.5 * dt), self.v)
        if k == round(s.enter / dt) - 1:
            ls.vehicle.changeLane(self.sid, 0, dt)
        if s.exit is not None and k == round(s.exit / dt) - 1:
            ls.vehicle.changeLane(self.sid, 1, dt)

    def _insert(self, ls: ModuleType, dt: float, ref: tuple[str, F, F, F, F, I64]) -> None:
        fid, p, v, a, length, lanes = ref
        i = self.script.follower
        j = max(s for s in range(i) if lanes[s] == 0)  # the slot ahead on lane 0
        ahead = p[j] + v[j] * dt + 0.5 * a[j] * dt * dt
        here = p[i] + v[i] * dt + 0.5 * a[i] * dt * dt
        front, speed = traffic.spawn(self.script, here, v[i] + a[i] * dt, ahead - length[j] - here)
        self.p, self.v = float(front), float(max(0.0, speed))
        lane_pos = ls.vehicle.getLanePosition(fid) + (self.p - p[i])
        ls.vehicle.add(
            self.sid, ROUTE_ID, typeID=self.sid, depart="now", departLane="1",
            departPos=repr(float(lane_pos)), departSpeed=repr(self.v),
        )  # fmt: skip

    def after_step(self, ls: ModuleType, k: int, dt: float, got: Mapping[str, Any]) -> None:
        """At step ``k`` (after SUMO reached ``t_k``): its state from SUMO (``got``: this
        step's subscription results; it subscribes once SUMO has it)."""
        if k < round(self.script.start / dt):
            return
        tc = ls.constants
        if not self.present:
            if self.sid not in ls.vehicle.getIDList():
                raise SimulationError(
                    f"SUMO could not place the cut-in intruder {self.sid} at t = {k * dt:.2f} s"
                    " (lane 1 beside the gap is occupied, or the road ended)"
                )
            cc.arm(ls, self.sid, self.vehicle)
            cc.set_fixed_acceleration(ls, self.sid, 0.0)
            self._odo0 = float(ls.vehicle.getDistance(self.sid))
            self.lane = int(ls.vehicle.getLaneIndex(self.sid))
            ls.vehicle.subscribe(
                self.sid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LANE_INDEX)
            )
        else:
            state = got.get(self.sid)
            if state is None:
                raise SimulationError(
                    f"the cut-in intruder {self.sid} left the SUMO network at t = {k * dt:.2f} s"
                )
            odometer = float(state[tc.VAR_DISTANCE])
            self.p += odometer - self._odo0
            self._odo0 = odometer
            self.v = float(state[tc.VAR_SPEED])
            self.a = float(state[tc.VAR_ACCELERATION])
            self.lane = int(state[tc.VAR_LANE_INDEX])
        self.trace.append((k, self.p, self.v, self.lane))
