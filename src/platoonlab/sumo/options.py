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
from typing import Any

from pydantic import ValidationError

from platoonlab.config import SumoCutIn, SumoHumans, SumoSection, format_validation
from platoonlab.errors import ConfigError
from platoonlab.sumo.drivers import DRIVERS
from platoonlab.sumo.engine import SumoOptions
from platoonlab.sumo.traffic import CutIn, HumanTraffic, Traffic

# The table's models live in platoonlab.config (importable without SUMO); kept here by
# their historical names.
HumansTable = SumoHumans
CutInTable = SumoCutIn
SumoTable = SumoSection


def sumo_options(
    data: SumoSection | Mapping[str, Any], base_dir: Path | None = None
) -> SumoOptions:
    """A ``[sumo]`` table (validated, or a raw mapping) as :class:`SumoOptions`;
    :class:`ConfigError` naming the dotted key (``sumo.cut_in.ahead_of: must be >= 1, got 0``)."""
    if isinstance(data, SumoSection):
        table = data
    else:
        try:
            table = SumoSection.model_validate(dict(data))
        except ValidationError as exc:
            raise format_validation(exc, "sumo") from None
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
