"""The base of every config table and the bounded quantities its fields use.

:class:`Section` is strict (no coercion: ``"0.1"`` is not a number), frozen, rejects unknown
keys and non-finite numbers; :class:`OpenSection` is the same but keeps unknown keys, for
the tables whose remaining keys another model validates (a controller's gains).

The aliases below are the field types of every table: SI units, and bounds whose reasons are
in :mod:`platoonlab.bounds`. Every number must also be finite: :class:`Section` sets
``allow_inf_nan=False`` and :func:`~platoonlab.config.numbers.check_finite` rejects inf and
nan in any table, the controller's gains and the ``[[vehicles]]`` overrides included.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict, Field, ValidationError

from platoonlab import bounds as lim

Probability = Annotated[float, Field(ge=0, le=1)]

Tau = Annotated[float, Field(ge=lim.TAU_MIN, le=lim.TAU_MAX)]  # [s]
Headway = Annotated[float, Field(ge=0, le=lim.HEADWAY_MAX)]  # [s]
Distance = Annotated[float, Field(ge=0, le=lim.DISTANCE_MAX)]  # [m]
PosDistance = Annotated[float, Field(gt=0, le=lim.DISTANCE_MAX)]  # [m]
Offset = Annotated[float, Field(ge=-lim.DISTANCE_MAX, le=lim.DISTANCE_MAX)]  # [m]
Position = Annotated[float, Field(ge=-lim.POSITION_MAX, le=lim.POSITION_MAX)]  # [m]
Speed = Annotated[float, Field(ge=-lim.SPEED_MAX, le=lim.SPEED_MAX)]  # [m/s]
PosSpeed = Annotated[float, Field(gt=0, le=lim.SPEED_MAX)]  # [m/s]
NonNegSpeed = Annotated[float, Field(ge=0, le=lim.SPEED_MAX)]  # [m/s]
Accel = Annotated[float, Field(ge=-lim.ACCEL_MAX, le=lim.ACCEL_MAX)]  # [m/s^2]
PosAccel = Annotated[float, Field(gt=0, le=lim.ACCEL_MAX)]  # [m/s^2]
NonNegAccel = Annotated[float, Field(ge=0, le=lim.ACCEL_MAX)]  # [m/s^2]
Delay = Annotated[float, Field(ge=0, le=lim.DELAY_MAX)]  # [s]
PosDelay = Annotated[float, Field(gt=0, le=lim.DELAY_MAX)]  # [s]
Time = Annotated[float, Field(ge=0, le=lim.DURATION_MAX)]  # [s]


def _auto_or_bool(value: object) -> object:
    if value == "auto" or isinstance(value, bool):
        return value
    raise ValueError(f'must be "auto", true or false, got {value!r}')


AutoBool = Annotated[Literal["auto"] | bool, BeforeValidator(_auto_or_bool)]
"""A switch whose ``"auto"`` the subsystem resolves (``[safety]``, ``[gap_check]``)."""
PosTime = Annotated[float, Field(gt=0, le=lim.DURATION_MAX)]  # [s]
ClockOffset = Annotated[float, Field(ge=-lim.DURATION_MAX, le=lim.DURATION_MAX)]  # [s]
Rate = Annotated[float, Field(gt=0, le=lim.RATE_MAX)]  # [Hz]
Omega = Annotated[float, Field(gt=0, le=lim.OMEGA_MAX)]  # [rad/s]
Phase = Annotated[float, Field(ge=-lim.PHASE_MAX, le=lim.PHASE_MAX)]  # [rad]
Wall = Annotated[float, Field(gt=0, le=lim.WALL_MAX)]  # [s, wall clock]


class Section(BaseModel):
    """Base of every config table: strict types, frozen, unknown keys rejected, finite."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, populate_by_name=True, allow_inf_nan=False
    )


class OpenSection(BaseModel):
    """As :class:`Section`, but unknown keys are kept (``model_extra``) for another model
    to validate: the controller's and the fallback's gains, a vehicle's gain overrides."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=True, allow_inf_nan=False)


def located(exc: ValidationError, prefix: tuple[int | str, ...]) -> ValidationError:
    """``exc`` with ``prefix`` before every error location (the entry a registry's schema
    validated: a leader segment, a jitter, a loss model's table)."""
    errors: list[Any] = [{**e, "loc": (*prefix, *e["loc"])} for e in exc.errors(include_url=False)]
    return ValidationError.from_exception_data(exc.title, errors)
