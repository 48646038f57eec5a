"""Gain models of the built-in controllers (validated from ``[controller]``)."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field


class Gains(BaseModel):
    """Base of every controller's gain model: strict, frozen, unknown keys rejected."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class LinearGains(Gains):
    """The paper's linear MPF law (eq. ``control_input_with_uniform_delay``)."""

    kp: float = Field(gt=0, description="position-error gain [1/s^2]")
    kv: float = Field(ge=0, description="speed-error gain [1/s]")
    ka: float = Field(ge=0, description="acceleration-error gain [-]")


class AccGains(Gains):
    """ACC on own sensors: ``u = kp (gap - h v - d) + kv (v_pred - v)``."""

    kp: float = Field(default=0.2, gt=0, description="spacing-error gain [1/s^2]")
    kv: float = Field(default=0.7, ge=0, description="relative-speed gain [1/s]")
    headway: float | None = Field(
        default=None, ge=0, description="ACC time headway [s]; default: spacing.headway"
    )


class PloegGains(Gains):
    """Ploeg et al. (2011) CACC: ``h u' = -u + kp e + kd e' + u_{i-1}``."""

    kp: float = Field(default=0.2, gt=0, description="spacing-error gain [1/s^2]")
    kd: float = Field(default=0.7, ge=0, description="spacing-error-rate gain [1/s]")
