"""A single-threaded periodic scheduler: each node runs at its own rate on a fixed grid.

Deadlines lie on an absolute grid ``start + k period`` (no drift); a tick that is late by
more than a period skips the missed ones instead of bursting. Every task keeps the measured
periods between its ticks, from which :class:`LoopStats` reports the jitter, and counts its
*missed deadlines*: a tick that starts more than half a period after its deadline misses
it, and every grid point skipped after a long stall counts as one more miss.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from platoonlab.interrupt import StopRequest


@dataclass(frozen=True)
class LoopStats:
    """Measured periods of one loop [s, platform time]: mean, std, p99 and max deviation."""

    name: str
    nominal: float
    ticks: int
    mean: float
    std: float
    p99_dev: float
    max_dev: float
    missed: int = 0  # deadlines missed (see the module docstring)

    def to_dict(self) -> dict[str, float | int | str]:
        return dict(self.__dict__)

    def __str__(self) -> str:
        return (
            f"{self.name}: {1 / self.nominal:.1f} Hz, {self.ticks} ticks, period"
            f" {self.mean * 1e3:.2f} ms ± {self.std * 1e3:.2f} ms,"
            f" |dev| p99 {self.p99_dev * 1e3:.2f} ms, max {self.max_dev * 1e3:.2f} ms,"
            f" {self.missed} missed deadlines"
        )


def loop_stats(name: str, nominal: float, periods: list[float], missed: int = 0) -> LoopStats:
    """Jitter of a loop from its measured periods ``periods`` [s] (nominal ``nominal``)."""
    x = np.asarray(periods, dtype=float)
    if x.size == 0:
        nan = float("nan")
        return LoopStats(name, nominal, 0, nan, nan, nan, nan, missed)
    dev = np.abs(x - nominal)
    return LoopStats(
        name,
        nominal,
        int(x.size),
        float(x.mean()),
        float(x.std()),
        float(np.quantile(dev, 0.99)),
        float(dev.max()),
        missed,
    )


@dataclass
class Task:
    """One periodic node: ``fn(now_ns)`` every ``period`` [s, wall clock]."""

    name: str
    period: float
    fn: Callable[[int], None]
    next_ns: int = 0
    last_ns: int | None = None
    periods: list[float] = field(default_factory=list)
    ticks: int = 0  # ticks while measuring
    missed: int = 0  # missed deadlines while measuring


class Scheduler:
    """Runs tasks at their rates until ``stop`` is set; ``idle()`` runs before every tick.

    Periods are measured only while ``measure()`` is true (the scenario runs).
    """

    def __init__(
        self,
        idle: Callable[[], None] | None = None,
        measure: Callable[[], bool] | None = None,
    ) -> None:
        self.tasks: list[Task] = []
        self.idle = idle
        self.measure = measure

    def add(self, name: str, period: float, fn: Callable[[int], None]) -> Task:
        task = Task(name, period, fn)
        self.tasks.append(task)
        return task

    def run(self, stop: StopRequest) -> None:
        now = time.time_ns()
        for task in self.tasks:
            task.next_ns = now
        while not stop.is_set():
            task = min(self.tasks, key=lambda tk: tk.next_ns)
            wait = (task.next_ns - time.time_ns()) * 1e-9
            if wait > 0 and stop.wait(wait):
                return
            if self.idle is not None:
                self.idle()
            now = time.time_ns()
            measuring = self.measure is None or self.measure()
            period_ns = round(task.period * 1e9)
            if task.last_ns is not None and measuring:
                task.periods.append((now - task.last_ns) * 1e-9)
            if measuring:
                task.ticks += 1
                task.missed += int(now - task.next_ns > period_ns // 2)
            task.last_ns = now if measuring else None
            task.fn(now)
            task.next_ns += period_ns
            if task.next_ns < now - period_ns:
                if measuring:  # the grid points jumped over are missed too
                    task.missed += (now - task.next_ns) // period_ns
                task.next_ns = now + period_ns
