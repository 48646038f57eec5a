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

from platoonlab.errors import SimulationError
from platoonlab.maneuver.plan import Intruder as IntruderScript
from platoonlab.sumo import intruder as intr
from platoonlab.sumo.lanes import lane_ranges, leaders

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


class Scene:
    """The lanes of the platoon ``ids`` and the ``scripts``' intruders in one SUMO run.

    ``lanes0`` (N,): each vehicle's lane at t = 0; ``range_max`` [m] the radar's reach."""

    def __init__(
        self,
        ids: Sequence[str],
        lanes0: Sequence[int],
        scripts: Sequence[IntruderScript],
        range_max: float,
    ) -> None:
        self.ids = list(ids)
        self.lanes: I64 = np.array(lanes0, dtype=np.int64)
        self.range_max = range_max
        self._asked: I64 = self.lanes.copy()  # the lane each vehicle was last sent to
        self.intruders = [
            intr.Intruder(script=s, sid=f"intruder{s.maneuver}", type_id=f"intruder{s.maneuver}")
            for s in scripts
        ]

    def vtypes(self) -> list[dict[str, str]]:
        """The intruders' ``<vType>`` entries."""
        return [intr.vtype(x.type_id, x.script.length) for x in self.intruders]

    def subscribe(self, ls: ModuleType) -> None:
        """After insertion: every platoon vehicle's leader (all of them, the leader
        included) and lane."""
        tc = ls.constants
        for vid in self.ids:
            ls.vehicle.subscribe(
                vid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION, tc.VAR_LANE_INDEX)
            )
            ls.vehicle.subscribeLeader(vid, self.range_max)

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
        seen = leaders(got, self.ids, ls.constants.VAR_LEADER, pad, _SpeedOf(ls, speed))
        lane_ranges(seen, self.lanes, p, v, length, self.range_max, gap, gap_rate)

    def steer(self, ls: ModuleType, k: int, dt: float, wanted: I64, state: tuple[Any, ...]) -> None:
        """Before SUMO advances from step ``k``: send platoon vehicles to the ``wanted``
        lanes (N,) and script the intruders (``state``: see
        :meth:`platoonlab.sumo.intruder.Intruder.before_step`)."""
        for i, vid in enumerate(self.ids):
            if wanted[i] != self._asked[i]:
                if wanted[i] not in (0, 1):
                    raise SimulationError(f"vehicle {i}: no lane {wanted[i]} (0 or 1)")
                ls.vehicle.changeLane(vid, int(wanted[i]), dt)
                self._asked[i] = wanted[i]
        for x in self.intruders:
            x.before_step(ls, k, dt, (self.ids[x.script.follower], *state))

    def traffic(self) -> list[dict[str, Any]]:
        """The intruders' traces: ``{id, maneuver, follower, length, t, p, v, lane}``
        (lists, from its start)."""
        out = []
        for x in self.intruders:
            cols = list(zip(*x.trace, strict=True)) if x.trace else [(), (), (), ()]
            out.append(
                {"id": x.sid, "maneuver": x.script.maneuver, "follower": x.script.follower,
                 "length": x.script.length, "t": list(cols[0]), "p": list(cols[1]),
                 "v": list(cols[2]), "lane": list(cols[3])}
            )  # fmt: skip
        return out


class _SpeedOf(dict[str, float]):
    """Speeds by SUMO id; a vehicle not of ours (a human) is asked from SUMO."""

    def __init__(self, ls: ModuleType, known: Mapping[str, float]) -> None:
        super().__init__(known)
        self._ls = ls

    def __missing__(self, vid: str) -> float:
        return float(self._ls.vehicle.getSpeed(vid))
