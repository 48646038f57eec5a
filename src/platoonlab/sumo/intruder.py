"""The cut-in intruder of a ``[[maneuvers]] kind = "cut_in"`` as a SUMO vehicle.

SUMO moves it and changes its lanes; its script is the design's (issue 18, item 3):

* at ``start`` [s] it is on lane 1 beside the gap in front of follower ``F``, centred in
  that gap (front bumper at ``p_F + g/2 + L/2`` with ``g = p_{F-1} - L_{F-1} - p_F``), at
  ``F``'s speed, which it keeps;
* at ``enter = start + lane_change`` it is on lane 0 (the lane change ends there: SUMO's
  lane change is instantaneous and is requested one step before, so that from ``enter`` on
  SUMO's range sensors of the platoon see it, the "physics lane" of the native engine);
* on lane 0 it commands ``accel`` [m/s^2] for ``brake`` [s], then 0 (keeps its speed;
  never reverses), as ``v_{k+1} = max(0, v_k + a_k dt)`` through ``setSpeed`` with SUMO's
  speed checks off (speed mode 0: a human's Krauss model would not hold a script), so SUMO's
  ballistic update gives ``p_{k+1} = p_k + (v_k + v_{k+1}) dt / 2``, exact for a piecewise
  constant acceleration;
* with ``stay`` [s] it starts back after ``stay`` on lane 0 and is on lane 1 at ``exit =
  enter + stay + lane_change`` ("pass"), both times as
  :class:`platoonlab.maneuver.plan.Intruder` defines them for every engine.

It is inserted one step before ``start`` (SUMO inserts a vehicle during the next step, at
rest in that step, exactly at ``departPos``), at the place ``F`` reaches at ``start``
predicted to second order (``p + v dt + a dt^2 / 2``; the error is the change of ``a`` over
one step times ``dt^2 / 2``, below 1e-5 m for any lag here), since teleporting it there
(``moveTo``) would drive it through the vehicles it passes and SUMO reports that as a
collision. Its position in the platoon's frame is then its placement plus its odometer.
The intruder never communicates.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import ModuleType

import numpy as np
import numpy.typing as npt

from platoonlab.errors import SimulationError
from platoonlab.maneuver.plan import Intruder as IntruderScript
from platoonlab.sumo.routes import ROUTE_ID

F = npt.NDArray[np.float64]

INTRUDER_SPEED = 100.0  # maxSpeed of the intruders' vType: never caps the script [m/s]


def accel_at(script: IntruderScript, t: float, dt: float) -> float:
    """The intruder's command over ``[t, t + dt)`` [m/s^2]."""
    tol = 0.5 * dt
    return script.accel if script.enter - tol <= t < script.enter + script.brake - tol else 0.0


def vtype(type_id: str, length: float) -> dict[str, str]:
    """The intruder's ``<vType>``: its length, no minimum gap, never capped by SUMO."""
    return {
        "id": type_id,
        "carFollowModel": "Krauss",
        "sigma": "0",
        "length": repr(length),
        "minGap": "0",
        "maxSpeed": repr(INTRUDER_SPEED),
        "speedFactor": "1",
        "speedDev": "0",
        "accel": "50",
        "decel": "50",
        "emergencyDecel": "50",
    }


@dataclass
class Intruder:
    """The SUMO side of one :class:`IntruderScript`: its id ``sid`` and vType, its state
    in the platoon's frame, and its trace (``t, p, v, lane`` per step from ``start``)."""

    script: IntruderScript
    sid: str
    type_id: str
    p: float = math.nan
    v: float = math.nan
    lane: int = 1
    present: bool = False
    _odo0: float = 0.0
    trace: list[tuple[float, float, float, int]] = field(default_factory=list)

    def before_step(self, ls: ModuleType, k: int, dt: float, ref: tuple[str, F, F, F, F]) -> None:
        """At step ``k`` (before SUMO advances to ``k + 1``): insert, command, change lanes.
        ``ref`` is ``(sumo id of F, p, v, a, length)`` of the platoon (N,) at ``t_k``."""
        s = self.script
        k_start = round(s.start / dt)
        if k == k_start - 1:
            self._insert(ls, dt, ref)
            return
        if not self.present:
            return
        t = k * dt
        v_next = max(0.0, self.v + accel_at(s, t, dt) * dt)
        ls.vehicle.setSpeed(self.sid, v_next)
        if k == round(s.enter / dt) - 1:
            ls.vehicle.changeLane(self.sid, 0, dt)
        if s.exit is not None and k == round(s.exit / dt) - 1:
            ls.vehicle.changeLane(self.sid, 1, dt)

    def _insert(self, ls: ModuleType, dt: float, ref: tuple[str, F, F, F, F]) -> None:
        fid, p, v, a, length = ref
        i = self.script.follower
        ahead = p[i - 1] + v[i - 1] * dt + 0.5 * a[i - 1] * dt * dt
        here = p[i] + v[i] * dt + 0.5 * a[i] * dt * dt
        gap = ahead - length[i - 1] - here
        self.p = float(here + 0.5 * gap + 0.5 * self.script.length)
        self.v = float(max(0.0, v[i] + a[i] * dt))
        lane_pos = ls.vehicle.getLanePosition(fid) + (self.p - p[i])
        ls.vehicle.add(
            self.sid, ROUTE_ID, typeID=self.type_id, depart="now", departLane="1",
            departPos=repr(float(lane_pos)), departSpeed=repr(self.v),
        )  # fmt: skip

    def after_step(
        self, ls: ModuleType, k: int, dt: float, got: dict[str, dict[int, object]]
    ) -> None:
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
            self.present = True
            self._odo0 = float(ls.vehicle.getDistance(self.sid))
            ls.vehicle.setSpeedMode(self.sid, 0)
            ls.vehicle.setLaneChangeMode(self.sid, 0)
            ls.vehicle.setSpeed(self.sid, self.v)
            ls.vehicle.subscribe(self.sid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_LANE_INDEX))
        else:
            state = got.get(self.sid)
            if state is None:
                raise SimulationError(
                    f"the cut-in intruder {self.sid} left the SUMO network at t = {k * dt:.2f} s"
                )
            odometer = float(state[tc.VAR_DISTANCE])  # type: ignore[arg-type]
            self.p += odometer - self._odo0
            self._odo0 = odometer
            self.v = float(state[tc.VAR_SPEED])  # type: ignore[arg-type]
            self.lane = int(state[tc.VAR_LANE_INDEX])  # type: ignore[call-overload]
        self.trace.append((k * dt, self.p, self.v, self.lane))
