"""The ``[ros1]`` table resolved: how each vehicle's ROS 1 robot is wired to the bridge.

The table's schema, with an example, is :mod:`platoonlab.config.ros1` (:class:`Ros1Section`,
validated with the rest of the config, importable without rospy); :func:`robot` resolves it
for one vehicle into :class:`RobotSettings`, ``[[ros1.robots]]`` entries overriding the
table's defaults per vehicle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from pydantic import ValidationError

from platoonlab.config.errors import format_validation
from platoonlab.config.ros1 import Ros1Section
from platoonlab.errors import ConfigError

__all__ = ["RobotSettings", "Ros1Section", "robot", "section_of"]


@dataclass(frozen=True)
class RobotSettings:
    """Everything the bridge of vehicle ``index`` needs about its robot (resolved names)."""

    index: int
    namespace: str
    cmd_vel: str
    odom: str
    imu: str
    scan: str
    lidar_offset: float  # [m]
    scan_center: float  # [rad]
    scan_width: float  # [rad]
    scan_reduce: str
    max_speed: float  # [m/s]
    watchdog_timeout: float  # [s, wall clock]
    rate: float  # [Hz, wall clock]


def _join(namespace: str, name: str) -> str:
    if name.startswith("/"):
        return name
    return namespace.rstrip("/") + "/" + name


def robot(section: Ros1Section, index: int, vehicles: int) -> RobotSettings:
    """The settings of vehicle ``index`` (0 = leader) of a platoon of ``vehicles``."""
    if not 0 <= index < vehicles:
        raise ConfigError(f"ros1: vehicle index must be in 0..{vehicles - 1}, got {index}")
    for k, entry in enumerate(section.robots):
        if entry.index >= vehicles:
            raise ConfigError(
                f"ros1.robots[{k}].index: must be < platoon.vehicles ({vehicles}),"
                f" got {entry.index}"
            )
    ov = next((e for e in section.robots if e.index == index), None)

    def pick(name: str) -> Any:
        value = getattr(ov, name) if ov is not None else None
        return getattr(section, name) if value is None else value

    raw_ns = str(pick("namespace"))
    try:
        ns = raw_ns.format(i=index, k=index + 1)
    except (KeyError, IndexError, ValueError):
        raise ConfigError(
            f"ros1.namespace: only {{i}} and {{k}} may be substituted, got {raw_ns!r}"
        ) from None
    if not ns.startswith("/"):
        ns = "/" + ns
    return RobotSettings(
        index=index,
        namespace=ns,
        cmd_vel=_join(ns, str(pick("cmd_vel"))),
        odom=_join(ns, str(pick("odom"))),
        imu=_join(ns, str(pick("imu"))),
        scan=_join(ns, str(pick("scan"))),
        lidar_offset=float(pick("lidar_offset")),
        scan_center=float(pick("scan_center")),
        scan_width=float(pick("scan_width")),
        scan_reduce=section.scan_reduce,
        max_speed=float(pick("max_speed")),
        watchdog_timeout=section.watchdog_timeout,
        rate=section.rate,
    )


def section_of(data: dict[str, Any]) -> Ros1Section:
    """Validate the ``[ros1]`` table of a config document (absent: the defaults)."""
    table = data.get("ros1", {})
    try:
        return Ros1Section.model_validate(table)
    except ValidationError as exc:
        raise format_validation(exc, "ros1") from None
