"""The cut-in intruders of the native engine: where they appear, their lane and command.

An intruder (:class:`~platoonlab.maneuver.plan.Intruder`) appears at its ``start`` in lane
1 beside the gap in front of its follower F, its centre in the middle of that gap (front at
``p_F + g_F / 2 + L / 2``, ``g_F`` F's gap then) at F's speed with zero acceleration; it is
in lane 0 at ``start + lane_change`` and commands ``accel`` for ``brake`` s, then 0 (the lag
lets it settle at a constant speed); with ``stay`` it is back in lane 1 at
``start + lane_change + stay + lane_change`` and drives on there. Its plant is the follower's
lag ``tau a' + a = u`` (the engine advances it with the same exact step as the platoon).
It never communicates. Units: s, m, m/s, m/s^2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.maneuver.plan import Intruder

F = npt.NDArray[np.float64]

ABSENT = -1
"""The lane of an intruder before it appears."""


def lane(car: Intruder, t: float, eps: float = 1e-9) -> int:
    """The intruder's lane at ``t`` [s] for the physics: :data:`ABSENT` before its start, 1
    while it changes into the lane, 0 in it, 1 after it has changed out again."""
    if t < car.start - eps:
        return ABSENT
    if t < car.enter - eps:
        return 1
    out = car.exit
    if out is not None and t >= out - eps:
        return 1
    return 0


def command(car: Intruder, t: float, eps: float = 1e-9) -> float:
    """Its command at ``t`` [m/s^2]: ``accel`` during the ``brake`` s after it enters."""
    if car.enter - eps <= t < car.enter + car.brake - eps:
        return car.accel
    return 0.0


def spawn(car: Intruder, p_follower: float, v_follower: float, gap: float) -> tuple[float, float]:
    """Its front position [m] and speed [m/s] when it appears beside the follower's gap."""
    return p_follower + 0.5 * gap + 0.5 * car.length, v_follower


@dataclass(frozen=True)
class TrafficTrace:
    """The intruders over a run: ``p, v`` (T, K) [m, m/s] (NaN before they appear),
    ``lane`` (T, K) (:data:`ABSENT` before), ``length`` and ``follower`` per intruder, and
    the maneuver each comes from."""

    p: F
    v: F
    lane: npt.NDArray[np.int8]
    length: tuple[float, ...]
    follower: tuple[int, ...]
    maneuver: tuple[int, ...]

    def to_dict(self) -> dict[str, object]:
        """JSON-serialisable summary (no trajectories)."""
        return {
            "intruders": [
                {"maneuver": k, "follower": f, "length": ln}
                for k, f, ln in zip(self.maneuver, self.follower, self.length, strict=True)
            ]
        }
