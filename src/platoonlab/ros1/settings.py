"""The ``[ros1]`` table: how each vehicle's ROS 1 robot is wired to the bridge.

Validated like every other table (:class:`platoonlab.config.Section`: strict, frozen,
unknown keys rejected); :func:`robot` resolves it for one vehicle into
:class:`RobotSettings`, with ``[[ros1.robots]]`` entries overriding per vehicle::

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
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from platoonlab.errors import ConfigError

if TYPE_CHECKING:
    from platoonlab.config import Config

WATCHDOG_DEADLINE = 0.2
"""The bridge must answer silence with zero speed within this [s] (issue 8)."""


class Section(BaseModel):
    """As :class:`platoonlab.config.Section` (strict, frozen, unknown keys rejected).

    Repeated here, not imported, so that ``platoonlab.config`` can import this module to
    hold ``ros1: Ros1Section`` in its ``RawConfig`` without an import cycle.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, populate_by_name=True)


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
    from platoonlab.config import _validation

    table = data.get("ros1", {})
    try:
        return Ros1Section.model_validate(table)
    except ValidationError as exc:
        raise _validation(exc, "ros1") from None


def load(path: str | Path) -> tuple[Config, Ros1Section]:
    """Read a platoon config with its ``[ros1]`` table.

    Until :class:`platoonlab.config.RawConfig` holds ``ros1`` itself, the table is taken
    out of the document before the rest is validated by :func:`platoonlab.config.parse`.
    """
    from platoonlab import config as cfg

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such config file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read: {exc}") from None
    section = section_of(data)
    if "ros1" not in cfg.RawConfig.model_fields:
        data.pop("ros1", None)
    return cfg.parse(data, source=p.resolve()), section
