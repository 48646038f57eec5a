"""``[sumo]``: how ``--engine sumo`` runs the platoon (the schema only).

Owned by :mod:`platoonlab.sumo`: :func:`platoonlab.sumo.options.sumo_options` resolves it.
It lives here so that a config with a ``[sumo]`` table validates without SUMO installed.
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from platoonlab import bounds as lim
from platoonlab.config.base import NonNegSpeed, Offset, PosDistance, PosSpeed, Section, Time


class SumoHumans(Section):
    """``[sumo.humans]``: Krauss drivers on lane 1 (see :mod:`platoonlab.sumo.traffic`)."""

    vehicles: int = Field(default=5, ge=1, le=lim.VEHICLES_MAX, description="count")
    spacing: PosDistance = Field(default=40.0, description="between them [m]")
    ahead: Offset = Field(default=20.0, description="first one ahead of the leader [m]")
    speed: NonNegSpeed = Field(default=0.0, description="initial speed [m/s]")
    sigma: float = Field(default=0.5, ge=0, le=1, description="Krauss imperfection [-]")
    max_speed: PosSpeed = Field(default=30.0, description="[m/s]")
    length: PosDistance = Field(default=4.5, description="[m]")


class SumoCutIn(Section):
    """``[sumo.cut_in]``: a vehicle changes into the platoon's lane."""

    at: Time = Field(description="time of the lane change [s]")
    ahead_of: int = Field(ge=1, le=lim.VEHICLES_MAX, description="the follower it cuts in front of")
    length: PosDistance = Field(default=4.5, description="[m]")
    duration: Time = Field(default=0.0, description="lane-change duration [s]")


class SumoSection(Section):
    """``[sumo]``: how ``--engine sumo`` runs the platoon (extra ``[sumo]``)."""

    net: str | None = Field(default=None, description="a .net.xml, relative to the config")
    route: tuple[str, ...] | None = Field(
        default=None, strict=False, min_length=1, description="the platoon's edges in order"
    )
    step_method: Literal["ballistic", "euler"] = Field(
        default="ballistic", description="SUMO's position update"
    )
    driver: str = Field(
        default="platoonlab",
        description="who computes the commands: our laws, or 'plexe' (Plexe's PLOEG/ACC)",
    )
    humans: SumoHumans | None = None
    cut_in: SumoCutIn | None = None
