"""``[vehicle]``, ``[sensors]``, ``[lowlevel]`` and the ``[[vehicles]]`` overrides.

Units: s, m, m/s, m/s^2, m/s^3, Hz. The plant is ``tau a' + a = u`` (eq. ``vehicel_model``).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import (
    Accel,
    Distance,
    Headway,
    NonNegAccel,
    NonNegSpeed,
    Offset,
    OpenSection,
    PosDistance,
    PosSpeed,
    Rate,
    Section,
    Speed,
    Tau,
)


class VehicleSection(Section):
    tau: Tau = Field(description="powertrain lag [s] (eq. vehicel_model)")
    length: Distance = Field(default=0.0, description="vehicle length [m]")
    accel_limits: tuple[Accel, Accel] | None = Field(
        default=None, strict=False, description="[min, max] acceleration [m/s^2]"
    )
    max_speed: PosSpeed | None = Field(default=None, description="top speed [m/s]")
    allow_reverse: bool = Field(default=False, description="may the speed go below 0")

    @model_validator(mode="after")
    def _check(self) -> VehicleSection:
        if self.accel_limits is not None:
            lo, hi = self.accel_limits
            if not lo < 0 < hi:
                raise ValueError(f"accel_limits: must satisfy min < 0 < max, got [{lo}, {hi}]")
        return self


class SensorsSection(Section):
    gap_noise: Distance = Field(default=0.0, description="std of the range sensor [m]")
    gap_bias: Offset = Field(default=0.0, description="bias of the range sensor [m]")
    speed_noise: NonNegSpeed = Field(default=0.0, description="std of odometry speed [m/s]")
    speed_bias: Speed = Field(default=0.0, description="bias of odometry speed [m/s]")
    accel_noise: NonNegAccel = Field(default=0.0, description="std of the IMU [m/s^2]")
    accel_bias: Accel = Field(default=0.0, description="bias of the IMU [m/s^2]")


class LowlevelSection(Section):
    rate: Rate = Field(default=50.0, description="low-level loop rate [Hz]")
    jerk_limit: Annotated[float, Field(gt=0, le=lim.JERK_MAX)] | None = Field(
        default=None, description="max |du/dt| [m/s^3]"
    )


class VehicleOverride(OpenSection):
    """One ``[[vehicles]]`` table: overrides for vehicle ``index`` (other keys: its gains)."""

    index: int = Field(ge=0)
    tau: Tau | None = None
    length: Distance | None = None
    headway: Headway | None = None
    standstill: PosDistance | None = None
