"""Lane-aware range sensing of the platoon in SUMO (``[[maneuvers]]`` runs).

The design's rule (issue 18, item 3): a platoon vehicle on lane 0 senses the nearest
vehicle ahead on lane 0, platoon or not: that is SUMO's leader (``getLeader``, bumper to
bumper; platoon vehicles carry no ``minGap``, and the 1 cm padding of a length-0 vehicle is
undone), so an intruder that SUMO has moved into the lane is seen, and a vehicle that left
for lane 1 is not. A leaver on lane 1 senses SUMO's leader on lane 1. With nothing ahead
the law gets :data:`~platoonlab.maneuver.plan.RANGE_MAX` and a range rate of 0. A joiner
on lane 1 (``tracks``) tracks the vehicle it will follow, the nearest lane-0 platoon vehicle
ahead of its slot: ``p_j - length_j - p_i`` by geometry (never a collision). This is the
rule of the native engine's :func:`platoonlab.maneuver.sensing.lane_gaps`, with SUMO's
leaders in place of its search.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from platoonlab.maneuver.plan import RANGE_MAX

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]


class Seen(NamedTuple):
    """SUMO's leader of a platoon vehicle on its lane."""

    gap: float  # bumper to bumper [m] (padding undone)
    speed: float  # [m/s]
    vid: str  # its SUMO id


def lane_ranges(
    ahead: Sequence[Seen | None],
    lanes: I64,
    tracks: B,
    p: F,
    v: F,
    length: F,
    gap: F,
    gap_rate: F,
) -> None:
    """Fill ``gap, gap_rate`` (N,) [m, m/s] of every vehicle.

    ``ahead[i]``: SUMO's leader of vehicle ``i`` on its lane, or None; ``lanes`` (N,) the
    platoon's lanes; ``tracks`` (N,) the joiners on lane 1; ``p, v, length`` (N,) its
    front bumpers [m], speeds [m/s] and lengths [m].
    """
    for i in range(p.shape[0]):
        if tracks[i]:
            j = i - 1
            while j >= 0 and lanes[j] != 0:
                j -= 1
            if j < 0:  # nothing of the platoon ahead on lane 0
                gap[i], gap_rate[i] = RANGE_MAX, 0.0
            else:
                gap[i] = p[j] - length[j] - p[i]
                gap_rate[i] = v[j] - v[i]
            continue
        seen = ahead[i]
        if seen is None:
            gap[i], gap_rate[i] = RANGE_MAX, 0.0
        else:
            gap[i] = seen.gap
            gap_rate[i] = seen.speed - v[i]


def leaders(
    got: Mapping[str, Mapping[int, object]],
    ids: Sequence[str],
    var_leader: int,
    pad: Mapping[str, float],
    speed: Mapping[str, float],
) -> list[Seen | None]:
    """SUMO's subscribed leaders of the platoon ``ids``; ``pad`` the padding [m] and
    ``speed`` the speed [m/s] of every vehicle a platoon vehicle may see (platoon and
    traffic)."""
    out: list[Seen | None] = []
    for vid in ids:
        seen = got[vid].get(var_leader)
        if not isinstance(seen, tuple) or not seen or not seen[0]:
            out.append(None)
            continue
        other, dist = str(seen[0]), float(seen[1])
        out.append(Seen(dist + pad.get(other, 0.0), speed[other], other))
    return out
