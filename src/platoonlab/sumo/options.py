"""The ``[sumo]`` table: how a config runs in SUMO, validated into :class:`SumoOptions`.

Keys (all optional)::

    [sumo]
    net = "road.net.xml"        # a user's network, relative to the config file; default:
                                # a straight road from netgenerate, long enough
    route = ["E0", "E1"]        # the platoon's edges in order; default: the first edge
    step_method = "ballistic"   # or "euler": SUMO's position update
    driver = "platoonlab"       # or "plexe": Plexe's PLOEG/ACC compute the commands

    [sumo.humans]               # Krauss drivers on lane 1 (see platoonlab.sumo.traffic)
    vehicles = 5                # count
    spacing = 40.0              # [m]
    ahead = 20.0                # [m] in front of the leader
    speed = 0.0                 # initial speed [m/s]
    sigma = 0.5                 # Krauss imperfection [-]
    max_speed = 30.0            # [m/s]
    length = 4.5                # [m]

    [sumo.cut_in]
    at = 20.0                   # [s]
    ahead_of = 2                # the follower the intruder cuts in front of
    length = 4.5                # [m]
    duration = 0.0              # lane-change duration [s]
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from platoonlab.errors import ConfigError
from platoonlab.sumo.drivers import DRIVERS
from platoonlab.sumo.engine import SumoOptions
from platoonlab.sumo.traffic import CutIn, HumanTraffic, Traffic


class _Table(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class HumansTable(_Table):
    vehicles: int = Field(default=5, ge=1)
    spacing: float = Field(default=40.0, gt=0)
    ahead: float = 20.0
    speed: float = Field(default=0.0, ge=0)
    sigma: float = Field(default=0.5, ge=0, le=1)
    max_speed: float = Field(default=30.0, gt=0)
    length: float = Field(default=4.5, gt=0)


class CutInTable(_Table):
    at: float = Field(ge=0)
    ahead_of: int = Field(ge=1)
    length: float = Field(default=4.5, gt=0)
    duration: float = Field(default=0.0, ge=0)


class SumoTable(_Table):
    net: str | None = None
    route: tuple[str, ...] | None = Field(default=None, strict=False, min_length=1)
    step_method: Literal["ballistic", "euler"] = "ballistic"
    driver: str = "platoonlab"
    humans: HumansTable | None = None
    cut_in: CutInTable | None = None


def sumo_options(data: Mapping[str, Any], base_dir: Path | None = None) -> SumoOptions:
    """Validate a ``[sumo]`` table into :class:`SumoOptions`; :class:`ConfigError` naming
    the dotted key (``sumo.cut_in.ahead_of: must be >= 1, got 0``)."""
    try:
        table = SumoTable.model_validate(dict(data))
    except ValidationError as exc:
        err = exc.errors(include_url=False)[0]
        where = ".".join(str(p) for p in ("sumo", *err["loc"]))
        if err["type"] == "extra_forbidden":
            msg = "unknown key"
        else:
            msg = f"{err['msg'][0].lower()}{err['msg'][1:]}, got {err.get('input')!r}"
        raise ConfigError(f"{where}: {msg}") from None
    if table.driver not in DRIVERS:
        raise ConfigError(f"sumo.driver: must be one of {', '.join(DRIVERS)}, got {table.driver!r}")
    net = None
    if table.net is not None:
        net = Path(table.net)
        if not net.is_absolute() and base_dir is not None:
            net = base_dir / net
    humans = HumanTraffic(**table.humans.model_dump()) if table.humans is not None else None
    cut = CutIn(**table.cut_in.model_dump()) if table.cut_in is not None else None
    return SumoOptions(
        net=net,
        route=table.route,
        step_method=table.step_method,
        driver=table.driver,
        traffic=Traffic(humans=humans, cut_in=cut),
    )
