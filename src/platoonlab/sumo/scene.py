"""What SUMO does for a ``[[maneuvers]]`` run: lanes, lane changes, intruders, ranges.

* The platoon's lanes are SUMO's (subscribed lane index of each vehicle): lane 0 the
  platoon's (the rightmost), lane 1 the adjacent one. A joiner departs on lane 1.
* When a vehicle's agent says it is on another lane (its "physics lane", the end of its
  lane change), SUMO is asked to change it there before its next step
  (``changeLane``; SUMO's lane change is instantaneous, speed and position kept, with lane
  change mode 0 so SUMO neither refuses nor adds lane changes of its own).
* Each cut-in's intruder is a SUMO vehicle (:mod:`platoonlab.sumo.intruder`).
* Ranges: :func:`platoonlab.sumo.lanes.lane_ranges` on SUMO's leaders.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import VehicleParams
from platoonlab.maneuver.plan import Intruder as IntruderScript
from platoonlab.maneuver.sensing import NOBODY
from platoonlab.maneuver.traffic import ABSENT, TrafficTrace
from platoonlab.sumo import intruder as intr
from platoonlab.sumo.lanes import Seen, lane_ranges, leaders

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

LOOKAHEAD = 1000.0
"""[m] how far SUMO looks for each platoon vehicle's leader; nothing within it is
"nothing ahead" (:data:`platoonlab.maneuver.plan.RANGE_MAX` to the law)."""
OTHER = -2
"""Who is ahead: a vehicle of SUMO's traffic (a human), neither a slot nor an intruder."""


class Scene:
    """The lanes of the platoon ``ids`` and the ``scripts``' intruders in one SUMO run.

    ``lanes0`` (N,): each vehicle's lane at t = 0; ``vehicles`` the platoon's parameters
    (an intruder has its follower's plant); ``joiners`` the slots that join (on lane 1
    their range sensor tracks the lane-0 vehicle ahead of their slot)."""

    def __init__(
        self,
        ids: Sequence[str],
        lanes0: Sequence[int],
        scripts: Sequence[IntruderScript],
        vehicles: Sequence[VehicleParams],
        joiners: Sequence[int],
    ) -> None:
        self.ids = list(ids)
        self.lanes: I64 = np.array(lanes0, dtype=np.int64)
        self.joiner = np.zeros(len(ids), dtype=np.bool_)
        self.joiner[list(joiners)] = True
        self._asked: I64 = self.lanes.copy()  # the lane each vehicle was last sent to
        self.intruders = [
            intr.Intruder(script=s, sid=f"intruder{s.maneuver}", vehicle=vehicles[s.follower])
            for s in scripts
        ]
        n = len(self.ids)
        self._code = {vid: i for i, vid in enumerate(self.ids)}
        self._code.update({x.sid: n + c for c, x in enumerate(self.intruders)})
        self.seen: list[Seen | None] = [None] * n

    def vtypes(self) -> list[dict[str, str]]:
        """The intruders' ``<vType>`` entries (one each, named as the vehicle)."""
        return [intr.vtype(x.sid, x.vehicle, x.script.length) for x in self.intruders]

    def subscribe(self, ls: ModuleType) -> None:
        """After insertion: every platoon vehicle's leader (all of them, the leader
        included) and lane."""
        tc = ls.constants
        for vid in self.ids:
            ls.vehicle.subscribe(
                vid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LANE_INDEX)
            )
            ls.vehicle.subscribeLeader(vid, LOOKAHEAD)

    def read(self, ls: ModuleType, k: int, dt: float, got: Mapping[str, Any]) -> None:
        """At step ``k``: the platoon's lanes and the intruders' states from SUMO."""
        tc = ls.constants
        for i, vid in enumerate(self.ids):
            self.lanes[i] = int(got[vid][tc.VAR_LANE_INDEX])
        for x in self.intruders:
            x.after_step(ls, k, dt, dict(got))

    def sense(
        self,
        ls: ModuleType,
        got: Mapping[str, Any],
        p: F,
        v: F,
        length: F,
        pad: Mapping[str, float],
        gap: F,
        gap_rate: F,
    ) -> None:
        """Every platoon vehicle's true range and range rate (lane aware)."""
        speed = {vid: float(v[i]) for i, vid in enumerate(self.ids)}
        for x in self.intruders:
            if x.present:
                speed[x.sid] = x.v
        self.seen = leaders(got, self.ids, ls.constants.VAR_LEADER, pad, _SpeedOf(ls, speed))
        tracks = self.joiner & (self.lanes == 1)
        lane_ranges(self.seen, self.lanes, tracks, p, v, length, gap, gap_rate)

    def physical(self) -> tuple[F, I64]:
        """Of the last :meth:`sense`: each platoon vehicle's gap [m] to the nearest vehicle
        ahead on its own lane (NaN: none) and who that is (the native engine's code: a
        slot ``j``, ``N + c`` for intruder ``c``, :data:`OTHER` for a human)."""
        n = len(self.ids)
        gap = np.full(n, np.nan)
        who = np.full(n, NOBODY, dtype=np.int64)
        for i, seen in enumerate(self.seen):
            if seen is not None:
                gap[i] = seen.gap
                who[i] = self._code.get(seen.vid, OTHER)
        return gap, who

    def steer(
        self,
        ls: ModuleType,
        k: int,
        dt: float,
        wanted: I64,
        state: tuple[F, F, F, F],
        hold: intr.Hold,
    ) -> None:
        """Before SUMO advances from step ``k``: send platoon vehicles to the ``wanted``
        lanes (N,) and script the intruders (``state``: the platoon's ``p, v, a,
        length``, see :meth:`platoonlab.sumo.intruder.Intruder.before_step`)."""
        for i, vid in enumerate(self.ids):
            if wanted[i] != self._asked[i]:
                ls.vehicle.changeLane(vid, int(wanted[i]), dt)
                self._asked[i] = wanted[i]
        for x in self.intruders:
            x.before_step(ls, k, dt, (self.ids[x.script.follower], *state, self.lanes), hold)

    def traffic(self, samples: int) -> TrafficTrace:
        """The intruders' traces over the run's ``samples`` steps (the native engine's
        :class:`~platoonlab.maneuver.traffic.TrafficTrace`)."""
        k = len(self.intruders)
        p, v = np.full((samples, k), np.nan), np.full((samples, k), np.nan)
        lane = np.full((samples, k), ABSENT, dtype=np.int8)
        for c, x in enumerate(self.intruders):
            for step, pc, vc, lc in x.trace:
                if step < samples:
                    p[step, c], v[step, c], lane[step, c] = pc, vc, lc
        return TrafficTrace(
            p=p,
            v=v,
            lane=lane,
            length=tuple(x.script.length for x in self.intruders),
            follower=tuple(x.script.follower for x in self.intruders),
            maneuver=tuple(x.script.maneuver for x in self.intruders),
        )


class _SpeedOf(dict[str, float]):
    """Speeds by SUMO id; a vehicle not of ours (a human) is asked from SUMO."""

    def __init__(self, ls: ModuleType, known: Mapping[str, float]) -> None:
        super().__init__(known)
        self._ls = ls

    def __missing__(self, vid: str) -> float:
        return float(self._ls.vehicle.getSpeed(vid))
