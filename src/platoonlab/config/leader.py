"""``[leader]``: the leader's acceleration profile as a list of segments.

Units: s, m/s^2, rad/s, rad. The profile these describe is built by :mod:`platoonlab.scenario`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import Accel, Omega, Phase, Section, Time


class StepSegment(Section):
    kind: Literal["step"]
    start: Time
    end: Time | None = None
    value: Accel


class RampSegment(Section):
    kind: Literal["ramp"]
    start: Time
    end: Time
    value: Accel = Field(description="value reached at 'end' [m/s^2]")
    hold: bool = Field(default=True, description="keep 'value' after 'end'")


class SineSegment(Section):
    kind: Literal["sine"]
    start: Time = 0.0
    end: Time | None = None
    amplitude: Accel
    omega: Omega
    phase: Phase = 0.0


class HalfSineSegment(Section):
    kind: Literal["half-sine"]
    start: Time
    amplitude: Accel
    omega: Omega


class BrakeToStopSegment(Section):
    kind: Literal["brake-to-stop"]
    start: Time
    value: Annotated[float, Field(ge=-lim.ACCEL_MAX, lt=0)]


class TrajectorySegment(Section):
    kind: Literal["trajectory"]
    file: str = Field(description="CSV with columns t and a (or v); relative to the config")
    column: Literal["a", "v"] = "a"
    start: Time = 0.0


Segment = Annotated[
    StepSegment
    | RampSegment
    | SineSegment
    | HalfSineSegment
    | BrakeToStopSegment
    | TrajectorySegment,
    Field(discriminator="kind"),
]
SEGMENT_KINDS = ("step", "ramp", "sine", "half-sine", "brake-to-stop", "trajectory")


class LeaderSection(Section):
    segments: tuple[Segment, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _check(self) -> LeaderSection:
        for k, seg in enumerate(self.segments):
            end = getattr(seg, "end", None)
            if end is not None and end <= seg.start:
                raise ValueError(f"segments[{k}].end: must be > start ({seg.start}), got {end}")
        return self
