"""``[leader]``: the leader's acceleration profile as a list of segments.

Units: s, m/s^2, rad/s, rad. The profile these describe is built by :mod:`platoonlab.scenario`.

Each entry is validated by the schema registered for its ``kind`` in
:data:`SEGMENT_SCHEMAS`; a kind of a user's module is registered (schema and profile) with
:func:`platoonlab.scenario.segment` and named in the config as ``"file.py:kind"`` (or
``"package.module:kind"``), which imports the module first.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    SerializeAsAny,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from platoonlab import bounds as lim
from platoonlab import plugins
from platoonlab.config.base import Accel, Omega, Phase, Section, Time, located
from platoonlab.errors import ConfigError


class LeaderSegment(Section):
    """Base of every segment's schema: its ``kind`` and the time it starts [s]."""

    kind: str
    start: Time


class StepSegment(LeaderSegment):
    kind: Literal["step"]
    start: Time
    end: Time | None = None
    value: Accel


class RampSegment(LeaderSegment):
    kind: Literal["ramp"]
    start: Time
    end: Time
    value: Accel = Field(description="value reached at 'end' [m/s^2]")
    hold: bool = Field(default=True, description="keep 'value' after 'end'")


class SineSegment(LeaderSegment):
    kind: Literal["sine"]
    start: Time = 0.0
    end: Time | None = None
    amplitude: Accel
    omega: Omega
    phase: Phase = 0.0


class HalfSineSegment(LeaderSegment):
    kind: Literal["half-sine"]
    start: Time
    amplitude: Accel
    omega: Omega


class BrakeToStopSegment(LeaderSegment):
    kind: Literal["brake-to-stop"]
    start: Time
    value: Annotated[float, Field(ge=-lim.ACCEL_MAX, lt=0)]


class TrajectorySegment(LeaderSegment):
    kind: Literal["trajectory"]
    file: str = Field(description="CSV with columns t and a (or v); relative to the config")
    column: Literal["a", "v"] = "a"
    start: Time = 0.0


SEGMENT_SCHEMAS: dict[str, type[LeaderSegment]] = {
    "step": StepSegment,
    "ramp": RampSegment,
    "sine": SineSegment,
    "half-sine": HalfSineSegment,
    "brake-to-stop": BrakeToStopSegment,
    "trajectory": TrajectorySegment,
}
"""Registry: segment kind -> the Section schema of its ``[[leader.segments]]`` entry. The
profile each kind draws is registered beside it in :data:`platoonlab.scenario.SEGMENTS`
(:func:`platoonlab.scenario.segment` registers both)."""

SEGMENT_KINDS = tuple(SEGMENT_SCHEMAS)
"""The built-in kinds (the tags pydantic adds to an error location)."""

Segment = LeaderSegment
"""A validated segment: an instance of its kind's schema."""


def register_segment_schema(kind: str, schema: type[LeaderSegment]) -> None:
    """Make ``kind = "<kind>"`` validate with ``schema``, a :class:`LeaderSegment` (its
    ``kind`` may be narrowed to ``Literal["<kind>"]``)."""
    if not (isinstance(schema, type) and issubclass(schema, LeaderSegment)):
        raise TypeError(
            f"segment {kind!r}: the schema must subclass platoonlab.config.LeaderSegment"
        )
    SEGMENT_SCHEMAS[kind] = schema


def segment_schema(kind: str, base_dir: Path | None, field: str) -> type[LeaderSegment]:
    """The schema of ``kind``: a registered one, or the module a ``"file.py:name"``
    reference names is imported (its :func:`platoonlab.scenario.segment` registers
    ``name``) and ``name``'s schema returned. :class:`ConfigError` names ``field``."""
    how = "@platoonlab.scenario.segment(kind, Schema)"
    name = plugins.resolve(SEGMENT_SCHEMAS, kind, base_dir, field, what="segment kind", how=how)
    return SEGMENT_SCHEMAS[name]


def segment_name(kind: str) -> str:
    """The registered name of a kind: ``"file.py:chirp"`` -> ``"chirp"``."""
    return kind.rpartition(":")[2]


def _validate_segments(data: Any, context: Any) -> Any:
    """Each entry of ``[[leader.segments]]`` validated by the schema its ``kind`` names.

    A reference kind (``"file.py:chirp"``) is kept as written, so a config dumped and parsed
    again (a sweep, a map) imports the same module; the entry is validated as kind
    ``chirp``. ``context["base_dir"]`` is the config's folder.
    """
    if not isinstance(data, list | tuple):
        return data  # the field's own type check reports it
    base_dir = context.get("base_dir") if isinstance(context, dict) else None
    out: list[Any] = []
    for k, entry in enumerate(data):
        if isinstance(entry, LeaderSegment) or not isinstance(entry, dict):
            out.append(entry)
            continue
        kind = entry.get("kind")
        if kind is None:
            raise ValueError(f"segments[{k}].kind: required key is missing")
        if not isinstance(kind, str):
            raise ValueError(f"segments[{k}].kind: must be a string, got {kind!r}")
        try:
            schema = segment_schema(kind, base_dir, f"segments[{k}].kind")
        except ConfigError as exc:
            raise ValueError(str(exc)) from None  # pydantic adds the table: leader.segments...
        name = segment_name(kind)
        try:
            seg = schema.model_validate({**entry, "kind": name}, context=context)
        except ValidationError as exc:
            raise located(exc, ("segments", k)) from None
        out.append(seg if name == kind else seg.model_copy(update={"kind": kind}))
    return tuple(out)


class LeaderSection(Section):
    segments: tuple[SerializeAsAny[LeaderSegment], ...] = Field(default=(), strict=False)

    @model_validator(mode="before")
    @classmethod
    def _segments(cls, data: Any, info: ValidationInfo) -> Any:
        if isinstance(data, dict) and "segments" in data:
            return {**data, "segments": _validate_segments(data["segments"], info.context)}
        return data

    @model_validator(mode="after")
    def _check(self) -> LeaderSection:
        for k, seg in enumerate(self.segments):
            end = getattr(seg, "end", None)
            if end is not None and end <= seg.start:
                raise ValueError(f"segments[{k}].end: must be > start ({seg.start}), got {end}")
        return self
