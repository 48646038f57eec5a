"""``[ros1]``: how each vehicle's ROS 1 robot is wired to the bridge (the schema only).

Owned by :mod:`platoonlab.ros1`: :func:`platoonlab.ros1.settings.robot` resolves it for one
vehicle, with ``[[ros1.robots]]`` entries overriding per vehicle::

    [ros1]
    namespace = "/robot{k}"     # {k} = index + 1, {i} = index: /robot1 is the leader
    lidar_offset = 0.2          # m, LIDAR behind the front bumper (the paper's Magni)
    scan_center = 0.0           # rad, the front in the LIDAR frame (pi if mounted backwards)
    scan_width = 0.35           # rad, full width of the front sector
    watchdog_timeout = 0.15     # s (wall clock), silence after which cmd_vel is zero

    [[ros1.robots]]
    index = 2
    namespace = "/magni_c"
    scan_center = 3.14159
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field, model_validator

from platoonlab.config.base import Section

WATCHDOG_DEADLINE = 0.2
"""The bridge must answer silence with zero speed within this [s] (issue 8)."""


class RobotOverride(Section):
    """One ``[[ros1.robots]]`` table: overrides for vehicle ``index``."""

    index: int = Field(ge=0)
    namespace: str | None = None
    cmd_vel: str | None = None
    odom: str | None = None
    imu: str | None = None
    scan: str | None = None
    lidar_offset: float | None = Field(default=None, ge=0)
    scan_center: float | None = None
    scan_width: float | None = Field(default=None, gt=0, le=2 * math.pi)
    max_speed: float | None = Field(default=None, gt=0)


class Ros1Section(Section):
    """``[ros1]``: topics, namespaces, front sector, LIDAR offset and watchdog of the robots."""

    namespace: str = Field(
        default="/robot{k}", description="ROS namespace; {k} = index + 1, {i} = index"
    )
    cmd_vel: str = Field(default="cmd_vel", description="geometry_msgs/Twist, relative to ns")
    odom: str = Field(default="odom", description="nav_msgs/Odometry, relative to ns")
    imu: str = Field(default="imu", description="sensor_msgs/Imu, relative to ns")
    scan: str = Field(default="scan", description="sensor_msgs/LaserScan, relative to ns")
    lidar_offset: float = Field(
        default=0.2, ge=0, description="LIDAR behind the front bumper [m] (the paper: 0.2)"
    )
    scan_center: float = Field(default=0.0, description="the front in the LIDAR frame [rad]")
    scan_width: float = Field(
        default=0.35, gt=0, le=2 * math.pi, description="full width of the front sector [rad]"
    )
    scan_reduce: Literal["median", "min"] = Field(
        default="median", description="how the sector's valid rays become one range"
    )
    max_speed: float = Field(default=1.0, gt=0, description="cmd_vel clamp [m/s] (Magni: 1)")
    watchdog_timeout: float = Field(
        default=0.15, gt=0, description="command silence before zero speed [s, wall clock]"
    )
    rate: float = Field(default=50.0, gt=0, description="cmd_vel re-send rate [Hz, wall clock]")
    robots: tuple[RobotOverride, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _check(self) -> Ros1Section:
        worst = self.watchdog_timeout + 1.0 / self.rate
        if worst >= WATCHDOG_DEADLINE:
            raise ValueError(
                f"watchdog_timeout: timeout + 1/rate must be < {WATCHDOG_DEADLINE} s,"
                f" got {self.watchdog_timeout:g} + {1.0 / self.rate:g}"
            )
        seen: set[int] = set()
        for k, entry in enumerate(self.robots):
            if entry.index in seen:
                raise ValueError(f"robots[{k}].index: vehicle {entry.index} is given twice")
            seen.add(entry.index)
        return self
