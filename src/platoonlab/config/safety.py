"""``[safety]``: the safety supervisor between the law and the low level.

The stage and its guarantee are in :mod:`platoonlab.step.safety`; this is the schema only.
Units: m, s, m/s^2, 1/s^2.

``enabled`` is ``"auto"`` (the default), ``true`` or ``false``: ``"auto"`` is off in
``simulate`` and ``sweep`` (the paper's experiment had no supervisor, and the goldens are its
runs) and on in the runtime (``launch``), which only an explicit ``enabled = false`` turns
off.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import AutoBool, Delay, Distance, Section

Decel = Annotated[float, Field(gt=0, le=lim.ACCEL_MAX)]  # [m/s^2]
DEFAULT_DECEL = 3.0
"""b [m/s^2] when ``safety.decel`` is not given and no follower has ``accel_limits``."""
BarrierRate = Annotated[float, Field(gt=0, le=lim.BARRIER_RATE_MAX)]  # [1/s^2]


class SafetySection(Section):
    enabled: AutoBool = Field(
        default="auto", description='"auto" (off in simulate, on in launch), true or false'
    )
    decel: Decel | None = Field(
        default=None,
        description="b: the deceleration every follower can always brake at [m/s^2]; default"
        " the weakest braking limit among the followers, min_i -vehicle.accel_limits[0]"
        f" ({DEFAULT_DECEL} m/s^2 when no follower has limits)",
    )
    pred_decel: Decel | None = Field(
        default=None,
        description="b_pred: the predecessor's worst-case deceleration [m/s^2] (default decel)",
    )
    accel: Decel = Field(
        default=2.0,
        description="the largest acceleration the supervisor lets the vehicle command [m/s^2]",
    )
    reaction: Delay = Field(
        default=0.0,
        description="extra reaction delay [s]: measurement age and actuation latency beyond"
        " the controller, low-level and jerk-limit delays the supervisor counts itself",
    )
    standstill: Distance = Field(
        default=0.2, description="d_min: the gap the supervisor keeps at the worst case [m]"
    )
    rate: BarrierRate = Field(
        default=20.0,
        description="barrier rate [1/s^2]: the ceiling is -decel + rate * h, so it starts to"
        " lower (rate * h < accel + decel) before the barrier h reaches 0",
    )

    @model_validator(mode="after")
    def _check(self) -> SafetySection:
        if self.pred_decel is not None and self.decel is not None and self.decel > self.pred_decel:
            raise ValueError(
                f"decel: must be <= pred_decel ({self.pred_decel}): the guarantee needs the"
                f" vehicle to brake no harder than its predecessor may, got {self.decel}"
            )
        return self

    def active(self, *, runtime: bool) -> bool:
        """Is the supervisor on: ``enabled``, with ``"auto"`` on in the runtime only."""
        if self.enabled == "auto":
            return runtime
        return bool(self.enabled)
