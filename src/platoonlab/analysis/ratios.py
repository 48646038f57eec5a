"""One string-stability ratio's sup and where it is reached, against 1.

Both the continuous report (``||P_i/P_{i-1}||∞`` and ``||E_i/E_{i-1}||∞`` of the exact
interconnection, :mod:`platoonlab.analysis.report`) and the sampled one (the sup over
(0, π/T_H] of the forcing-frequency components, :mod:`platoonlab.analysis.sampled`) state a
ratio the same way: a name such as ``E3/E2``, its norm and the peak frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

STRING_TOL = 1e-9  # relative slack of a norm against its bound 1 [-]


def finite(x: float) -> float | None:
    """JSON has no infinity or NaN: such a norm or frequency is written as null."""
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class RatioNorm:
    """A ratio's ``sup_ω |G|``, e.g. ``E_3/E_2``, and its peak frequency ``omega`` [rad/s]
    (0: the ω -> 0 limit; inf: the high-frequency limit), against 1."""

    name: str
    norm: float
    omega: float  # [rad/s]

    @property
    def holds(self) -> bool:
        return self.norm <= 1.0 + STRING_TOL

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "norm": finite(self.norm),
            "omega": finite(self.omega),
            "holds": self.holds,
        }
