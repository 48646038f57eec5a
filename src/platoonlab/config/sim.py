"""``[sim]``: duration, step, initial state and engine of a simulation.

Units: s, m, m/s.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import Position, PosTime, Section, Speed


class InitialSection(Section):
    positions: tuple[Position, ...] | None = Field(default=None, strict=False)
    speeds: tuple[Speed, ...] | None = Field(default=None, strict=False)


class SimSection(Section):
    duration: PosTime = Field(description="simulated time [s]")
    dt: Annotated[float, Field(ge=lim.DT_MIN)] = Field(description="integration step [s]")
    stop_on_collision: bool = True
    initial: InitialSection | None = None
    engine: Literal["native", "sumo"] = Field(
        default="native", description="the compiled engine, or SUMO co-simulation"
    )

    @model_validator(mode="after")
    def _check(self) -> SimSection:
        if self.dt > self.duration:
            raise ValueError(f"dt: must be <= duration ({self.duration}), got {self.dt}")
        return self
