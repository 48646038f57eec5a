"""The platform clock: ``t = (wall - t0) * time_scale`` [s], frozen at 0 before START."""

from __future__ import annotations

import time
from dataclasses import dataclass


def wall_ns() -> int:
    """Wall-clock time (CLOCK_REALTIME) [ns], the stamp of every message."""
    return time.time_ns()


@dataclass
class PlatformClock:
    """Platform time of this process; :meth:`start` is called on the GCS START command."""

    scale: float = 1.0
    t0_ns: int | None = None

    @property
    def started(self) -> bool:
        return self.t0_ns is not None

    def start(self, t0_ns: int) -> None:
        self.t0_ns = t0_ns

    def at(self, ns: int) -> float:
        """Platform time [s] at wall-clock time ``ns``; 0 before the start."""
        if self.t0_ns is None:
            return 0.0
        return max(0.0, (ns - self.t0_ns) * 1e-9 * self.scale)

    def now(self) -> float:
        """Platform time now [s]."""
        return self.at(wall_ns())

    def running(self) -> bool:
        """True once the platform time has passed 0."""
        return self.t0_ns is not None and wall_ns() >= self.t0_ns
