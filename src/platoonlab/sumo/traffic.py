"""Human-driven traffic next to the platoon and a cut-in into it.

Human drivers are SUMO's Krauss model (vType ``human``) on the lane left of the platoon
(lane 1; the platoon drives on lane 0, the rightmost). They keep their lane (lane-change
mode 0) so that the only interaction with the platoon is the scripted cut-in:

``CutIn(at, ahead_of=i)``
    at time ``at`` [s] a human vehicle appears on lane 1 beside the gap in front of
    follower ``i`` (halfway between vehicle ``i - 1``'s rear and ``i``'s front) at ``i``'s
    speed and changes into the platoon's lane. From then on follower ``i``'s range sensor
    sees the intruder, while its V2V data still come from the platoon.
"""

from __future__ import annotations

from dataclasses import dataclass
from types import ModuleType

import numpy as np
import numpy.typing as npt

from platoonlab.errors import SimulationError
from platoonlab.sumo.routes import ROUTE_ID

F = npt.NDArray[np.float64]

CUT_IN_ID = "cutin"  # SUMO id of the cut-in vehicle


@dataclass(frozen=True)
class HumanTraffic:
    """``vehicles`` Krauss drivers on lane 1 at t = 0, ``spacing`` [m] apart starting at
    ``ahead`` [m] in front of the platoon's leader, at ``speed`` [m/s], with Krauss'
    driver imperfection ``sigma`` [-] and desired speed ``max_speed`` [m/s]."""

    vehicles: int = 5
    spacing: float = 40.0
    ahead: float = 20.0
    speed: float = 0.0
    sigma: float = 0.5
    max_speed: float = 30.0
    length: float = 4.5


@dataclass(frozen=True)
class CutIn:
    """A human vehicle of ``length`` [m] cutting in front of follower ``ahead_of`` at ``at``
    [s]; its lane change takes ``duration`` [s]."""

    at: float
    ahead_of: int
    length: float = 4.5
    duration: float = 0.0


@dataclass(frozen=True)
class Traffic:
    """Everything besides the platoon: background ``humans`` and an optional ``cut_in``."""

    humans: HumanTraffic | None = None
    cut_in: CutIn | None = None

    @property
    def lanes(self) -> int:
        """Lanes the road needs: 2 when anything drives beside the platoon."""
        return 2 if self.humans is not None or self.cut_in is not None else 1


def human_vtype(humans: HumanTraffic | None, cut_in: CutIn | None) -> dict[str, str]:
    """Attributes of the ``human`` vType (Krauss)."""
    h = humans or HumanTraffic()
    return {
        "id": "human",
        "carFollowModel": "Krauss",
        "sigma": repr(h.sigma),
        "length": repr(cut_in.length if cut_in is not None and humans is None else h.length),
        "maxSpeed": repr(h.max_speed),
        "speedDev": "0",
        "minGap": "2.5",
    }


def check_traffic(traffic: Traffic, n: int, duration: float) -> None:
    """:class:`SimulationError` naming the key if ``traffic`` does not fit the platoon of
    ``n`` vehicles and the run of ``duration`` [s]."""
    cut = traffic.cut_in
    if cut is None:
        return
    if not 1 <= cut.ahead_of < n:
        raise SimulationError(f"cut_in.ahead_of: must be a follower 1..{n - 1}, got {cut.ahead_of}")
    if cut.at > duration:
        raise SimulationError(
            f"cut_in.at: must be <= sim.duration ({duration:g} s), got {cut.at:g}"
        )


def add_humans(ls: ModuleType, traffic: Traffic, front: float) -> list[str]:
    """Insert the background humans (lane 1) ahead of the leader's ``front`` [m on the lane]."""
    h = traffic.humans
    if h is None:
        return []
    ids = []
    for m in range(h.vehicles):
        hid = f"human{m}"
        ls.vehicle.add(
            hid, ROUTE_ID, typeID="human", depart="now", departLane="1",
            departPos=repr(front + h.ahead + m * h.spacing), departSpeed=repr(h.speed),
        )  # fmt: skip
        ids.append(hid)
    return ids


def add_cut_in(ls: ModuleType, ids: list[str], cut: CutIn, p: F, v: F, length: F) -> None:
    """Insert the intruder on lane 1 beside the gap in front of follower ``cut.ahead_of``
    (it changes lanes once SUMO has inserted it, see :func:`change_lane`)."""
    i = cut.ahead_of
    lane_pos = ls.vehicle.getLanePosition(ids[i])
    front = lane_pos + 0.5 * (p[i - 1] - length[i - 1] - p[i]) + 0.5 * cut.length
    ls.vehicle.add(
        CUT_IN_ID, ROUTE_ID, typeID="human", depart="now", departLane="1",
        departPos=repr(float(front)), departSpeed=repr(float(v[i])),
    )  # fmt: skip


def change_lane(ls: ModuleType, cut: CutIn, dt: float) -> bool:
    """Send the intruder into the platoon's lane once it exists; true when done."""
    if CUT_IN_ID not in ls.vehicle.getIDList():
        return False
    ls.vehicle.setLaneChangeMode(CUT_IN_ID, 0)
    ls.vehicle.changeLane(CUT_IN_ID, 0, max(cut.duration, dt))
    return True
