"""The co-simulation's record: trajectories step by step, then the native engine's
:class:`~platoonlab.sim.result.SimulationResult` with its metrics and events."""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.sim import metrics as mx
from platoonlab.sim.kernel import FALLBACK, METRICS
from platoonlab.sim.result import SimulationResult
from platoonlab.step.pipeline import StepState
from platoonlab.step.stages import mode_codes

F = npt.NDArray[np.float64]


class Recorder:
    """Trajectories step by step; the native engine's metrics from them at the end."""

    def __init__(self, samples: int, ids: list[str]) -> None:
        n = len(ids)
        self.ids = {vid: i for i, vid in enumerate(ids)}
        self._pairs: set[tuple[str, str]] = set()
        shape = (samples, n)
        self.p, self.v, self.a, self.u = (np.full(shape, np.nan) for _ in range(4))
        self.mode = np.zeros(shape, dtype=np.int8)
        self.sumo_collisions: list[dict[str, Any]] = []

    def record(
        self,
        k: int,
        p: F,
        v: F,
        a: F,
        u: F,
        st: StepState,
        stopped: Any,
        length: F,
        simulation: Any,
    ) -> bool:
        """Store step ``k``; true on a collision (a platoon gap <= 0, or SUMO's report of
        a platoon vehicle hitting or hit by another vehicle: an intruder, a human)."""
        self.p[k], self.v[k], self.a[k], self.u[k] = p, v, a, u
        mode = self.mode[k]
        mode_codes(st.fallback, stopped, mode)
        hit = False
        if simulation.getCollidingVehiclesNumber() == 0:  # the cheap question first
            return bool(np.any(p[:-1] - p[1:] - length[:-1] <= 0.0))
        for c in simulation.getCollisions():
            pair = (c.collider, c.victim)
            if pair in self._pairs or not (c.collider in self.ids or c.victim in self.ids):
                continue  # SUMO repeats a collision while it lasts; humans among themselves
            self._pairs.add(pair)
            if c.collider in self.ids and c.victim in self.ids:
                continue  # within the platoon: the gap <= 0 of the trajectories decides
            platoon = c.collider if c.collider in self.ids else c.victim
            self.sumo_collisions.append(
                {"t": k * simulation.getDeltaT(), "vehicle": self.ids[platoon],
                 "predecessor": None, "other": c.victim if platoon == c.collider else c.collider,
                 "gap": None}
            )  # fmt: skip
            hit = True
        return hit or bool(np.any(p[:-1] - p[1:] - length[:-1] <= 0.0))

    def metrics(self, samples: int, gap: F, err: F, dt: float) -> F:
        """The accumulators of :data:`platoonlab.sim.kernel.METRICS` per vehicle, as the
        native kernel defines them (spacing-error metrics 0 and min gap inf for the leader)."""
        a, mode = self.a[:samples], self.mode[:samples]
        met = np.zeros((a.shape[1], len(METRICS)))
        col = METRICS.index
        met[:, col("max_abs_accel")] = np.max(np.abs(a), axis=0)
        if samples > 1:
            met[:, col("max_abs_jerk")] = np.max(np.abs(np.diff(a, axis=0)), axis=0) / dt
        fb = mode == FALLBACK
        met[:, col("fallback_time")] = fb.sum(axis=0) * dt
        met[:, col("fallback_episodes")] = (
            np.diff(fb.astype(np.int8), axis=0, prepend=0) == 1
        ).sum(axis=0)
        met[0, col("min_gap")] = np.inf
        met[1:, col("max_abs_spacing_error")] = np.max(np.abs(err[:, 1:]), axis=0)
        met[1:, col("sum_sq_spacing_error")] = np.sum(err[:, 1:] ** 2, axis=0)
        met[1:, col("min_gap")] = np.min(gap[:, 1:], axis=0)
        return met

    def result(self, config: Config, samples: int, dt: float, u_lag: int) -> SimulationResult:
        """The :class:`SimulationResult`; followers' commands read ``u_lag`` steps late
        are moved back onto their step."""
        t = np.arange(samples, dtype=np.float64) * dt
        if u_lag:
            self.u[: samples - u_lag, 1:] = self.u[u_lag:samples, 1:]
        p, v = self.p[:samples], self.v[:samples]
        length = np.array([veh.length for veh in config.vehicles])
        h = np.array([veh.headway for veh in config.vehicles])
        d = np.array([veh.standstill for veh in config.vehicles])
        gap = np.full_like(p, np.nan)
        gap[:, 1:] = p[:, :-1] - p[:, 1:] - length[:-1]
        err = gap - (h * v + d)
        mode = self.mode[:samples]
        collisions = mx.collisions(t, gap)
        collisions += [c for c in self.sumo_collisions if c["t"] <= t[-1]]
        collisions.sort(key=lambda e: (e["t"], e["vehicle"]))
        return SimulationResult(
            config=config,
            t=t,
            p=p,
            v=v,
            a=self.a[:samples],
            u=self.u[:samples],
            gap=gap,
            spacing_error=err,
            mode=mode,
            collisions=collisions,
            fallback=mx.fallback_episodes(t, mode),
            stopped_early=samples < self.p.shape[0],
            vehicle_metrics=mx.vehicle_metrics(self.metrics(samples, gap, err, dt), samples, dt),
        )
