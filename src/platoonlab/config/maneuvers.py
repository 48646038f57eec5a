"""``[[maneuvers]]``: join, leave and cut-in scenarios (schema only).

The protocol is :mod:`platoonlab.maneuver.protocol`, the per-vehicle state machines
:mod:`platoonlab.maneuver.agent`, the phases and the union topology
:mod:`platoonlab.maneuver.plan`. Units: s, m, m/s, m/s^2.

A maneuver names a *slot* ``vehicle`` of the platoon (the ``N`` vehicles keep their final
order for the whole run): the slot a joiner will occupy, the slot a leaver leaves, or, for
a cut-in, the follower the intruder cuts in front of. The keys that only one kind reads
(:data:`KIND_KEYS`) are refused on the others, so a typo cannot pass silently.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from platoonlab.config.base import Accel, PosDistance, PosTime, Section, Time

MANEUVER_KINDS = ("join", "leave", "cut_in")
"""The maneuver kinds."""

ManeuverKind = Literal["join", "leave", "cut_in"]

RATE_MAX = 10.0
"""[m/s] the largest gap open/close rate accepted: beyond it the gap changes faster than a
platoon's spacing dynamics follow (tau ~ 0.1-1 s), and the bound means nothing."""

GapRate = Annotated[float, Field(gt=0, le=RATE_MAX)]  # [m/s]

KIND_KEYS = {
    "behind": ("join",),
    "accel": ("leave", "cut_in"),
    "brake": ("cut_in",),
    "stay": ("cut_in",),
    "length": ("cut_in",),
}
"""The keys only some kinds read, and which."""


class ManeuverSection(Section):
    """One ``[[maneuvers]]`` entry."""

    kind: ManeuverKind = Field(description="join, leave or cut_in")
    vehicle: int = Field(
        ge=1, description="join/leave: the slot; cut_in: the follower it cuts in front of"
    )
    start: Time = Field(description="the request (join/leave) or the lane change (cut_in) [s]")
    rate: GapRate = Field(default=0.5, description="gap open/close rate bound [m/s]")
    behind: PosDistance = Field(
        default=15.0, description="join: the joiner starts this far behind its slot [m]"
    )
    lane_change: PosTime = Field(default=2.0, description="lane-change duration [s]")
    accel: Accel = Field(
        default=0.0,
        description="leave: the leaver's command in lane 1; cut_in: the intruder's [m/s^2]",
    )
    brake: Time = Field(default=0.0, description="cut_in: how long it applies accel [s]")
    stay: PosTime | None = Field(
        default=None, description="cut_in: it leaves the lane after this long [s]; omit: stays"
    )
    length: PosDistance = Field(default=4.5, description="cut_in: the intruder's length [m]")
    tolerance: PosDistance = Field(default=0.3, description="in-position / gap-open tolerance [m]")

    @model_validator(mode="after")
    def _kind_keys(self) -> ManeuverSection:
        for key, kinds in KIND_KEYS.items():
            if key in self.model_fields_set and self.kind not in kinds:
                raise ValueError(
                    f"{key}: only a {' or '.join(kinds)} maneuver takes it, not a {self.kind}"
                )
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """As parsed, without the keys another kind reads (so a dump parses again)."""
        data: dict[str, Any] = handler(self)
        for key, kinds in KIND_KEYS.items():
            if self.kind not in kinds:
                data.pop(key, None)
        return data

    @property
    def changes_slots(self) -> bool:
        """Does it change which slots are in the platoon (a join or a leave)?"""
        return self.kind != "cut_in"


def check_maneuvers(maneuvers: tuple[ManeuverSection, ...], vehicles: int, duration: float) -> None:
    """The rules that span tables, raising :class:`ValueError` with the dotted path (the
    config's validator reports it as one line): the slot is a follower of the platoon,
    the maneuver starts within the run, one maneuver per slot."""
    owner: dict[int, int] = {}
    for k, man in enumerate(maneuvers):
        where = f"maneuvers[{k}]"
        if man.vehicle >= vehicles:
            raise ValueError(
                f"{where}.vehicle: must be a follower slot (1..{vehicles - 1}), got {man.vehicle}"
            )
        if man.start >= duration:
            raise ValueError(
                f"{where}.start: must be < sim.duration ({duration:g} s), got {man.start:g}"
            )
        if man.vehicle in owner:
            raise ValueError(
                f"{where}.vehicle: slot {man.vehicle} already has maneuvers[{owner[man.vehicle]}]"
                " (one maneuver per slot)"
            )
        owner[man.vehicle] = k
