"""The simulator's check of a design: the designed config driven by its own leader profile.

``analyze`` proves the design exactly for the linear loop; this runs it through the engine
(limits, the config's leader profile, its comms) and reports what a stable loop can still
get wrong: a collision, the smallest gap, the largest spacing error ||e_i||∞ of any
follower. ``--max-spacing-error M`` [m] makes the last one a constraint: a design whose
simulation exceeds it is refused, and nothing is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from platoonlab.config import Config


@dataclass(frozen=True)
class SimulationCheck:
    """What the designed config did in the simulator."""

    collision: bool
    min_gap: float  # smallest gap of any follower [m]
    max_spacing_error: float  # largest |e_i(t)| of any follower [m]
    limit: float | None  # --max-spacing-error [m], None when not asked for

    @property
    def holds(self) -> bool:
        fits = self.limit is None or self.max_spacing_error <= self.limit
        return not self.collision and fits

    @property
    def reason(self) -> str:
        if self.collision:
            return "the simulation of the config's leader profile ends in a collision"
        if not self.holds:
            return (
                f"the simulation's largest spacing error {self.max_spacing_error:.4g} m exceeds"
                f" --max-spacing-error {self.limit:g} m (binding: the spacing-error limit)"
            )
        return ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "collision": self.collision,
            "min_gap": self.min_gap,
            "max_spacing_error": self.max_spacing_error,
            "max_spacing_error_limit": self.limit,
            "holds": self.holds,
        }

    def line(self) -> str:
        verdict = "holds" if self.holds else f"FAILS: {self.reason}"
        return (
            f"simulation of the leader profile: min gap {self.min_gap:.3f} m, largest spacing"
            f" error {self.max_spacing_error:.3f} m"
            + ("" if self.limit is None else f" (limit {self.limit:g} m)")
            + f"; {verdict}\n"
        )


def check(config: Config, limit: float | None) -> SimulationCheck:
    """Simulate ``config`` (its own leader profile and duration) and summarise it."""
    from platoonlab.sim import simulate

    result = simulate(config)
    rows = [m for m in result.vehicle_metrics if "max_abs_spacing_error" in m]
    emax = max((float(m["max_abs_spacing_error"]) for m in rows), default=0.0)
    gmin = min((float(m["min_gap"]) for m in rows), default=math.inf)
    return SimulationCheck(bool(result.collisions), gmin, emax, limit)
