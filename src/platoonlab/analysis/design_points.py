"""The objects a design search passes around: a candidate point, an uncertain scenario, and
a point's exact evaluation over a scenario set (worst cases and what binds)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from platoonlab.analysis.mpf_batch import FloatArray
from platoonlab.config import Config


@dataclass(frozen=True)
class Point:
    """One candidate: gains (1/s², 1/s, –) and headway [s]."""

    kp: float
    kv: float
    ka: float
    h: float
    vehicles: tuple[tuple[float, float, float], ...] = ()  # per follower 1..N-1, if designed

    def updates(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "controller.kp": self.kp,
            "controller.kv": self.kv,
            "controller.ka": self.ka,
            "spacing.headway": self.h,
        }
        if self.vehicles:
            out["platoon.vehicles"] = len(self.vehicles) + 1
            out["vehicles"] = [
                {"index": i, "kp": g[0], "kv": g[1], "ka": g[2]}
                for i, g in enumerate(self.vehicles, start=1)
            ]
        return out

    def truncated(self, vehicles: int) -> Point:
        """The design of a platoon of ``vehicles`` (leader included): per-follower gains cut
        to followers 1..vehicles-1. On MPF nobody listens backwards, so that platoon is the
        prefix of the designed one and keeps its verdicts."""
        if not self.vehicles:
            return self
        return replace(self, vehicles=self.vehicles[: vehicles - 1])

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kp": self.kp, "kv": self.kv, "ka": self.ka, "h": self.h}
        if self.vehicles:
            out["per_vehicle"] = [
                {"index": i, "kp": g[0], "kv": g[1], "ka": g[2]}
                for i, g in enumerate(self.vehicles, start=1)
            ]
        return out

    @staticmethod
    def of(g: FloatArray, h: float, vehicles: int = 0) -> Point:
        """From gains (3,) or per-vehicle gains (V, 3), padded with the last row to ``vehicles``."""
        if g.ndim == 1:
            return Point(float(g[0]), float(g[1]), float(g[2]), h)
        rows = [tuple(float(x) for x in row) for row in g]
        rows += [rows[-1]] * max(0, vehicles - len(rows))
        per = tuple((r[0], r[1], r[2]) for r in rows)
        return Point(per[0][0], per[0][1], per[0][2], h, per)


@dataclass(frozen=True)
class Scenario:
    """An uncertain parameter set: lag τ [s], delay Δ [s], vehicles N."""

    tau: float
    delay: float
    vehicles: int

    def to_dict(self) -> dict[str, float | int]:
        return {"tau": self.tau, "delay": self.delay, "vehicles": self.vehicles}


@dataclass(frozen=True)
class Evaluation:
    """A point judged exactly over a scenario set: worst cases and the binding constraint."""

    point: Point
    slack: float
    margins: dict[str, float]  # criterion name -> worst relative margin
    delay_margin: float  # worst exact Δ* [s]
    peak: float  # worst ||P_{N-1}/P_0||∞
    objective: float  # J of the margin objective
    worst: Scenario  # where the slack is smallest
    binding: str  # what limits the slack there
    max_spacing_error: float | None = None  # simulated under the leader profile [m]

    @property
    def feasible(self) -> bool:
        return self.slack >= 0

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.point.to_dict(),
            "slack": finite(self.slack),
            "feasible": self.feasible,
            "margins": {k: finite(v) for k, v in self.margins.items()},
            "delay_margin": finite(self.delay_margin),
            "peak_leader_to_last": finite(self.peak),
            "objective": finite(self.objective),
            "worst_case": self.worst.to_dict(),
            "binding": self.binding,
        } | (
            {}
            if self.max_spacing_error is None
            else {"max_spacing_error": finite(self.max_spacing_error)}
        )


def finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def designed_config(config: Config, point: Point, vehicles: int | None = None) -> Config:
    """``config`` with the designed gains and headway; ``vehicles``: for a platoon of that
    many (leader included), per-follower gains truncated to its followers."""
    pt = point if vehicles is None else point.truncated(vehicles)
    updates = pt.updates()
    if vehicles is not None:
        updates["platoon.vehicles"] = vehicles
    return config.replace(updates)
