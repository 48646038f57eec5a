"""``[platoon]`` (vehicles and topology) and ``[spacing]`` (the constant-time-headway policy).

Units: m, s. The topology names are those registered in :mod:`platoonlab.topology`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab import topology as topo
from platoonlab.config.base import Headway, PosDistance, Section
from platoonlab.config.errors import key_text
from platoonlab.errors import ConfigError


class PlatoonSection(Section):
    vehicles: int = Field(
        ge=2, le=lim.VEHICLES_MAX, description="vehicles in the platoon, leader included"
    )
    topology: str | None = Field(
        default=None, description="a registered topology (pf, plf, ..., mpf) or 'file.py:fn'"
    )
    predecessors: int | None = Field(default=None, ge=1, description="r of MPF")
    neighbors: dict[str, list[int]] | None = Field(default=None, description="explicit sets")

    @model_validator(mode="after")
    def _check(self) -> PlatoonSection:
        if self.topology is None and self.neighbors is None:
            raise ValueError("topology: required (or give 'neighbors')")
        if self.topology is not None and not topo.is_known(self.topology):
            raise ValueError(
                f"topology: unknown topology {self.topology!r} (known:"
                f" {', '.join(topo.known())}, or 'module:fn' / 'file.py:fn')"
            )
        if self.neighbors is not None and self.topology not in (None, "explicit"):
            raise ValueError(f"neighbors: only with topology 'explicit', got {self.topology!r}")
        if self.predecessors is not None and self.predecessors >= self.vehicles:
            raise ValueError(
                f"predecessors: must be < platoon.vehicles ({self.vehicles}),"
                f" got {self.predecessors}"
            )
        if self.predecessors is not None and self.topology in (None, topo.EXPLICIT):
            raise ValueError(f"predecessors: only with topology 'mpf', got {self.topology!r}")
        return self

    def build(self, base_dir: Path | None = None) -> topo.Topology:
        """The neighbour sets this section describes (a ``"file.py:fn"`` topology is
        imported relative to ``base_dir``, the config's folder)."""
        if self.neighbors is not None:
            parsed: dict[int, list[int]] = {}
            for key, nbrs in self.neighbors.items():
                if not key.isdigit():
                    raise ConfigError(
                        f"platoon.neighbors.{key_text(key)}: keys must be vehicle indices"
                    )
                parsed[int(key)] = nbrs
            return topo.explicit(self.vehicles, parsed)
        assert self.topology is not None  # guaranteed by _check
        return topo.make(self.topology, self.vehicles, self.predecessors, base_dir)


class SpacingSection(Section):
    policy: Literal["cth"] = "cth"
    headway: Headway = Field(description="time headway h [s]")
    standstill: PosDistance = Field(description="standstill gap d [m]")
