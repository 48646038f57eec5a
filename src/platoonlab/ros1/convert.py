"""ROS-side conversions of the bridge: pure functions on numbers, no ROS and no platoonlab.

Robot-Python safe (Python 3.8, stdlib only), so that the same code runs next to any rospy.

- :func:`twist_speed` — the speed put in ``geometry_msgs/Twist.linear.x`` [m/s];
- :func:`yaw` and :class:`LineFrame` — distance travelled along the platoon's line from
  ``nav_msgs/Odometry.pose.pose`` [m];
- :func:`front_range` — the range to the robot ahead from the front sector of a
  ``sensor_msgs/LaserScan`` [m];
- :func:`stamp_ns` — a ROS ``Time`` (secs, nsecs) as integer nanoseconds of ROS time.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

NAN = float("nan")


def stamp_ns(secs: int, nsecs: int) -> int:
    """A ROS 1 ``Time`` as nanoseconds of ROS time (never mixed with our clocks)."""
    return int(secs) * 1_000_000_000 + int(nsecs)


def twist_speed(v_ref: float, max_speed: float | None, allow_reverse: bool = False) -> float:
    """The commanded longitudinal speed [m/s]: finite, clamped to ``[0 or -max, max]``.

    A non-finite reference (a NaN from a broken upstream) is a stop, never a command.
    """
    if not math.isfinite(v_ref):
        return 0.0
    lo = -math.inf if allow_reverse else 0.0
    hi = math.inf
    if max_speed is not None:
        hi = max_speed
        lo = max(lo, -max_speed)
    return min(max(v_ref, lo), hi)


def yaw(qx: float, qy: float, qz: float, qw: float) -> float:
    """Heading [rad] of a unit quaternion (rotation about z, REP 103 ``odom`` frame)."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class LineFrame:
    """The platoon's line in the odometry frame: the robot's first pose and heading.

    :meth:`progress` is the distance travelled along that line [m] (forward positive),
    so a robot whose odometry does not start at the origin, or is not aligned with x,
    still reports how far it went along the platoon's direction.
    """

    def __init__(self) -> None:
        self.origin: tuple[float, float, float] | None = None  # (x0 [m], y0 [m], heading [rad])

    def progress(self, x: float, y: float, heading: float) -> float:
        if self.origin is None:
            self.origin = (x, y, heading)
        x0, y0, h0 = self.origin
        return (x - x0) * math.cos(h0) + (y - y0) * math.sin(h0)


def _min(values: Sequence[float]) -> float:
    return min(values)


def _median(values: Sequence[float]) -> float:
    s = sorted(values)
    k = len(s) // 2
    return s[k] if len(s) % 2 else 0.5 * (s[k - 1] + s[k])


REDUCERS: dict[str, Callable[[Sequence[float]], float]] = {"min": _min, "median": _median}
"""How the valid rays of the front sector become one range: name -> function."""


def _wrap(angle: float) -> float:
    """``angle`` [rad] wrapped to ``(-pi, pi]``."""
    return math.atan2(math.sin(angle), math.cos(angle))


def front_range(
    angle_min: float,
    angle_increment: float,
    ranges: Sequence[float],
    range_min: float,
    range_max: float,
    center: float = 0.0,
    width: float = 0.35,
    reduce: str = "median",
) -> float:
    """The distance [m] straight ahead to the robot in front, from the front sector's rays.

    Each valid ray's range ``r`` at angle ``phi`` off the front counts as ``r cos(phi)``,
    its component along the line (a flat rear face at distance ``D`` gives ``D`` for every
    ray that hits it), and the sector's values are reduced by ``reduce``. The sector is
    ``center ± width / 2`` [rad] in the LIDAR's frame (``center = pi`` for a LIDAR mounted
    backwards). A ray is valid when finite and within
    ``[range_min, range_max]`` (REP 117: out-of-range rays are ``inf`` or ``nan``). NaN when
    no ray in the sector is valid.
    """
    half = 0.5 * width
    valid = []
    for k, r in enumerate(ranges):
        if not (math.isfinite(r) and range_min <= r <= range_max):
            continue
        off = _wrap(angle_min + k * angle_increment - center)
        if abs(off) <= half + 1e-12:
            valid.append(float(r) * math.cos(off))
    if not valid:
        return NAN
    return REDUCERS[reduce](valid)
