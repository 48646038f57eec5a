"""A leader segment kind from outside platoonlab: a linear chirp, registered with its schema.

``amplitude sin(omega (t - start) + rate (t - start)^2 / 2)`` for ``start <= t < end``
[m/s^2]: the instantaneous frequency grows from ``omega`` at ``rate`` [rad/s^2].
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import Field

from platoonlab.config import Accel, LeaderSegment, Omega, Time
from platoonlab.scenario import FloatArray, segment


class ChirpSegment(LeaderSegment):
    kind: Literal["chirp"]
    start: Time
    end: Time
    amplitude: Accel
    omega: Omega
    rate: float = Field(default=0.01, ge=0, le=10, description="frequency slope [rad/s^2]")


def chirp_value(seg: ChirpSegment, t: FloatArray) -> FloatArray:
    """The chirp on ``t`` without its window."""
    x = t - seg.start
    out: FloatArray = seg.amplitude * np.sin(seg.omega * x + 0.5 * seg.rate * x * x)
    return out


@segment("chirp", ChirpSegment)
def chirp(seg: ChirpSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    on = (t >= seg.start - 1e-9) & (t < seg.end - 1e-9)
    return np.where(on, chirp_value(seg, t), 0.0)
