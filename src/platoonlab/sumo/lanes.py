"""Lane-aware range sensing of the platoon in SUMO (``[[maneuvers]]`` runs).

The design's rule (issue 18, item 3): a platoon vehicle on lane 0 senses the nearest
vehicle ahead on lane 0, platoon or not: that is SUMO's leader (``getLeader``, bumper to
bumper; platoon vehicles carry no ``minGap``, and the 1 cm padding of a length-0 vehicle is
undone), so an intruder that SUMO has moved into the lane is seen, and a vehicle that left
for lane 1 is not. Beyond the radar's reach ``range_max`` (or with nothing ahead) the law
gets ``range_max`` and a range rate of 0. A platoon vehicle on lane 1 (a joiner before its
merge, a leaver after it) tracks the vehicle it will follow, the nearest lane-0 platoon
vehicle ahead of its slot: ``p_j - length_j - p_i`` by geometry (never a collision).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import numpy.typing as npt

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


def lane_ranges(
    ahead: Sequence[tuple[float, float] | None],
    lanes: I64,
    p: F,
    v: F,
    length: F,
    range_max: float,
    gap: F,
    gap_rate: F,
) -> None:
    """Fill ``gap, gap_rate`` (N,) [m, m/s] of every vehicle.

    ``ahead[i]``: SUMO's leader of vehicle ``i`` on its lane as ``(gap, speed)`` [m, m/s]
    (gap already corrected for padding), or None; ``lanes`` (N,) the platoon's lanes;
    ``p, v, length`` (N,) its front bumpers [m], speeds [m/s] and lengths [m].
    """
    for i in range(p.shape[0]):
        if lanes[i] != 0:
            j = i - 1
            while j >= 0 and lanes[j] != 0:
                j -= 1
            if j < 0:  # nothing of the platoon ahead on lane 0
                gap[i], gap_rate[i] = range_max, 0.0
            else:
                gap[i] = p[j] - length[j] - p[i]
                gap_rate[i] = v[j] - v[i]
            continue
        seen = ahead[i]
        if seen is None or seen[0] > range_max:
            gap[i], gap_rate[i] = range_max, 0.0
        else:
            gap[i] = seen[0]
            gap_rate[i] = seen[1] - v[i]


def leaders(
    got: Mapping[str, Mapping[int, object]],
    ids: Sequence[str],
    var_leader: int,
    pad: Mapping[str, float],
    speed: Mapping[str, float],
) -> list[tuple[float, float] | None]:
    """SUMO's subscribed leaders of the platoon ``ids`` as ``(gap, speed)`` (see
    :func:`lane_ranges`); ``pad`` the padding [m] and ``speed`` the speed [m/s] of every
    vehicle a platoon vehicle may see (platoon and traffic)."""
    out: list[tuple[float, float] | None] = []
    for vid in ids:
        seen = got[vid].get(var_leader)
        if not isinstance(seen, tuple) or not seen or not seen[0]:
            out.append(None)
            continue
        other, dist = str(seen[0]), float(seen[1])
        out.append((dist + pad.get(other, 0.0), speed[other]))
    return out


def same_lane_gaps(p: F, length: F, lanes: I64) -> F:
    """(N,) each platoon vehicle's gap [m] to the nearest platoon vehicle ahead of its slot
    on its own lane (NaN when there is none): the physical gaps a collision is judged on
    (slot order is the physical order on a lane)."""
    out = np.full(p.shape[0], np.nan)
    for i in range(1, p.shape[0]):
        j = i - 1
        while j >= 0 and lanes[j] != lanes[i]:
            j -= 1
        if j >= 0:
            out[i] = p[j] - length[j] - p[i]
    return out
