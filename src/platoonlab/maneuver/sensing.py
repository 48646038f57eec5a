"""Lane-aware gaps: what each vehicle's range sensor sees and which pairs can collide.

Vehicles (the platoon's slots, then the intruders) are in lanes; gaps and collisions exist
only between vehicles of the same lane. A vehicle's physical gap is to the nearest vehicle
ahead in its lane (``p_ahead - L_ahead - p_i``, front bumpers, the one with the smallest
``p_ahead >= p_i``). The range sensor of a platoon vehicle in lane 0 reads that gap; of a
joiner in lane 1 (``tracks``), the gap to the nearest lane-0 slot ahead of its slot (its
sensors track the vehicle it will follow; never a collision); with nothing ahead
:data:`~platoonlab.maneuver.plan.RANGE_MAX`. Units: m, m/s.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from platoonlab.maneuver.plan import RANGE_MAX

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

NOBODY = -1
"""No vehicle ahead."""


class Gaps(NamedTuple):
    """One instant's gaps of ``M`` vehicles (platoon then intruders)."""

    physical: F  # (M,) to the nearest vehicle ahead in the own lane [m], NaN: none
    ahead: I64  # (M,) its index, NOBODY
    sensed: F  # (N,) what each slot's range sensor reads [m]
    rate: F  # (N,) its closing rate v_ahead - v_i [m/s] (0: nothing ahead)


def lane_gaps(
    p: F, v: F, length: F, lanes: npt.NDArray[np.int64], n: int, tracks: npt.NDArray[np.bool_]
) -> Gaps:
    """The :class:`Gaps` of vehicles at ``p, v`` with ``length`` in ``lanes`` (a negative
    lane: not on the road); the first ``n`` are the platoon's slots, and ``tracks[i]`` is
    true for a slot whose sensor tracks the nearest lane-0 slot ahead of it (a joiner)."""
    m = p.shape[0]
    physical = np.full(m, np.nan)
    ahead = np.full(m, NOBODY, dtype=np.int64)
    for i in range(m):
        if lanes[i] < 0:
            continue
        best = NOBODY
        for j in range(m):
            if j == i or lanes[j] != lanes[i]:
                continue
            in_front = p[j] > p[i] or (p[j] == p[i] and j < i)
            if in_front and (best == NOBODY or p[j] < p[best]):
                best = j
        if best != NOBODY:
            ahead[i] = best
            physical[i] = p[best] - p[i] - length[best]  # the kernel's order of operations
    sensed = np.full(n, RANGE_MAX)
    rate = np.zeros(n)
    for i in range(n):
        j = ahead[i]
        if tracks[i]:
            front = [s for s in range(i) if lanes[s] == 0]
            j = max(front) if front else NOBODY
        if j != NOBODY:
            sensed[i] = min(p[j] - p[i] - length[j], RANGE_MAX)
            rate[i] = v[j] - v[i]
    return Gaps(physical, ahead, sensed, rate)
