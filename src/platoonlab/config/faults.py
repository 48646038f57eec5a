"""``[[faults]]`` (injected sensor faults) and ``[gap_check]`` (the redundant gap check).

The stage that injects the faults is :mod:`platoonlab.step.faults`, the check and its
detection bounds :mod:`platoonlab.step.gapcheck`; this is the schema only. Units: m, s.

A fault hits follower ``vehicle`` from ``start`` for ``duration`` [s]. ``kind`` is one of
:data:`FAULT_KINDS`; ``size`` is the bias [m] (``bias``), the extra noise std [m]
(``noise``) or the offset [m] added to the predecessor's broadcast position as the vehicle
receives it (``spoof``), and must be left out (0) for ``stuck`` and ``dropout``.

``[gap_check] enabled`` is ``"auto"`` (the default), ``true`` or ``false``: ``"auto"`` is on
when the document has ``[[faults]]``, in ``simulate``, ``sweep`` and ``launch`` alike, and off
otherwise (so the goldens, runs without faults, and the runtime's fault-free runs stay as
they were: the runtime's fused positions have not been characterised for the check's
noise model yet, ``true`` turns it on there).
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import AutoBool, Offset, PosDistance, PosTime, Section, Time

FAULT_KINDS = ("stuck", "dropout", "bias", "noise", "spoof")
"""The fault kinds, in the order of their codes (1, 2, ...) in :mod:`platoonlab.step.faults`."""
SIZED = {"bias": "the bias [m]", "noise": "the noise std [m]", "spoof": "the offset [m]"}
"""The kinds that take a ``size``, and what it is."""

FaultKind = Literal["stuck", "dropout", "bias", "noise", "spoof"]


class FaultSection(Section):
    """One ``[[faults]]`` entry."""

    kind: FaultKind = Field(description="stuck, dropout, bias, noise or spoof")
    vehicle: int = Field(ge=1, description="the follower whose sensing fails (index >= 1)")
    start: Time = Field(description="onset [s]")
    duration: PosTime = Field(description="how long the fault lasts [s]")
    size: Offset = Field(
        default=0.0, description="bias [m], noise std [m] or spoof offset [m]; 0 otherwise"
    )

    @model_validator(mode="after")
    def _check(self) -> FaultSection:
        if self.kind in SIZED:
            if self.size == 0.0:
                raise ValueError(f"size: a {self.kind} fault needs {SIZED[self.kind]} != 0")
            if self.kind == "noise" and self.size < 0.0:
                raise ValueError(f"size: a noise std must be > 0, got {self.size}")
        elif self.size != 0.0:
            raise ValueError(f"size: a {self.kind} fault takes no size, got {self.size}")
        return self

    @property
    def end(self) -> float:
        """The end of the fault [s]."""
        return self.start + self.duration


Sigmas = Annotated[float, Field(gt=0, le=lim.CHECK_SIGMAS_MAX)]  # [-]


class GapCheckSection(Section):
    """``[gap_check]``: the thresholds of :mod:`platoonlab.step.gapcheck`."""

    enabled: AutoBool = Field(
        default="auto",
        description='"auto" (on when there are [[faults]]), true or false',
    )
    threshold: Sigmas = Field(
        default=20.0, description="H: the CUSUM threshold of the residual [standard deviations]"
    )
    drift: Sigmas = Field(
        default=0.5, description="kappa: the CUSUM drift of the residual [standard deviations]"
    )
    variance_threshold: Sigmas = Field(
        default=40.0, description="H_v: the threshold of the radar's innovation-variance CUSUM"
    )
    variance_drift: Sigmas = Field(
        default=4.0, description="k_v: its drift per tick (a multiple of the nominal variance)"
    )
    floor: PosDistance = Field(
        default=0.02,
        description="sigma_0 [m]: model error added to the noise stds (extrapolation, rounding)",
    )
    stuck_ticks: int = Field(
        default=3, ge=2, le=1000, description="identical radar readings that make it stuck"
    )
    max_age: PosTime = Field(
        default=1.0, description="V2V data older than this [s] is no gap source"
    )

    def active(self, *, faults: bool) -> bool:
        """Is the check on: ``enabled``, with ``"auto"`` on when there are ``faults``."""
        if self.enabled == "auto":
            return faults
        return bool(self.enabled)
