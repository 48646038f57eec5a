"""The record of a ``[[maneuvers]]`` co-simulation: the native maneuver engine's fields.

As :mod:`platoonlab.sim.stepped` records a maneuver run: ``gap`` and ``spacing_error``
are lane aware (to the nearest vehicle ahead on the own lane, an intruder included, here
SUMO's leader; NaN with none), collisions are the onsets of such a gap <= 0 labelled with
who is ahead (``predecessor`` a slot, or ``intruder``), plus an intruder running into a
platoon vehicle (SUMO's collision report, ``vehicle`` None) and SUMO's reports of a
human; ``lanes`` (T, N), ``maneuver_events`` and ``traffic``
(:class:`~platoonlab.maneuver.traffic.TrafficTrace`).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.sim import metrics as mx
from platoonlab.sim.kernel import METRICS
from platoonlab.sim.result import SimulationResult
from platoonlab.step.pipeline import StepState
from platoonlab.step.stages import mode_codes
from platoonlab.sumo.agents import Agents
from platoonlab.sumo.record import Recorder
from platoonlab.sumo.scene import Scene

F = npt.NDArray[np.float64]


class LaneRecorder(Recorder):
    """A :class:`~platoonlab.sumo.record.Recorder` of the ``scene``'s lanes and gaps."""

    def __init__(self, samples: int, ids: list[str], scene: Scene) -> None:
        super().__init__(samples, ids)
        n = len(ids)
        self.scene = scene
        self.lanes = np.zeros((samples, n), dtype=np.int8)
        self.gap = np.full((samples, n), np.nan)
        self.who = np.full((samples, n), -1, dtype=np.int64)
        self.du = np.zeros((samples, n))  # the supervisor's u_nominal - u [m/s^2]
        self._sids = {x.sid: c for c, x in enumerate(scene.intruders)}

    def record(
        self,
        k: int,
        p: F,
        v: F,
        a: F,
        u: F,
        st: StepState,
        stopped: Any,
        length: F,  # noqa: ARG002 - the gaps are SUMO's
        simulation: Any,
    ) -> bool:
        """Store step ``k``; true on a collision (a lane-aware gap <= 0, or SUMO's report
        of a platoon vehicle hit by an intruder or touching a human)."""
        self.p[k], self.v[k], self.a[k], self.u[k] = p, v, a, u
        self.lanes[k] = self.scene.lanes
        self.gap[k], self.who[k] = self.scene.physical()
        self.du[k] = st.dnom
        mode_codes(st.fallback, stopped, self.mode[k])
        hit = bool(np.any(np.nan_to_num(self.gap[k], nan=1.0) <= 0.0))
        if simulation.getCollidingVehiclesNumber() == 0:
            return hit
        t = k * simulation.getDeltaT()
        for c in simulation.getCollisions():
            pair = (c.collider, c.victim)
            if pair in self._pairs or c.collider in self.ids:
                continue  # repeated while it lasts; a platoon collider: its gap decides
            if c.victim not in self.ids:
                continue  # traffic among itself
            self._pairs.add(pair)
            if c.collider in self._sids:
                event = {"t": t, "vehicle": None, "intruder": self._sids[c.collider],
                         "predecessor": self.ids[c.victim], "gap": None}  # fmt: skip
            else:
                event = {"t": t, "vehicle": self.ids[c.victim], "predecessor": None,
                         "other": c.collider, "gap": None}  # fmt: skip
            self.sumo_collisions.append(event)
            hit = True
        return hit

    def maneuver_result(
        self,
        config: Config,
        samples: int,
        dt: float,
        u_lag: int,
        agents: Agents,
        safety: bool,
    ) -> SimulationResult:
        """The :class:`SimulationResult` with the maneuver fields, and with ``safety`` (the
        supervisor on) its departures and interventions, as the native engine reports them."""
        base = self.result(config, samples, dt, u_lag)
        n = base.n
        gap = self.gap[:samples].copy()
        gap[:, 0] = np.nan  # the leader's, as the native engines report it
        h = np.array([veh.headway for veh in config.vehicles])
        d = np.array([veh.standstill for veh in config.vehicles])
        err = gap - (h * base.v + d)
        collisions = mx.collisions(base.t, gap)
        for ev in collisions:
            j = int(self.who[round(ev["t"] / dt), ev["vehicle"]])
            ev["predecessor"] = j if 0 <= j < n else None
            if j >= n:
                ev["intruder"] = j - n
        collisions += [c for c in self.sumo_collisions if c["t"] <= base.t[-1]]
        collisions.sort(key=lambda ev: ev["t"])
        du = self.du[:samples].copy() if safety else None
        return dataclasses.replace(
            base,
            gap=gap,
            spacing_error=err,
            collisions=collisions,
            vehicle_metrics=mx.vehicle_metrics(
                self.lane_metrics(samples, gap, err, dt, du), samples, dt, safety=safety
            ),
            safety_departure=du,
            interventions=[] if du is None else mx.interventions(base.t, du, dt),
            lanes=self.lanes[:samples].copy(),
            maneuver_events=list(agents.events),
            traffic=self.scene.traffic(samples) if self.scene.intruders else None,
        )

    def lane_metrics(self, samples: int, gap: F, err: F, dt: float, du: F | None) -> F:
        """:meth:`Recorder.metrics` on lane-aware gaps (samples without a vehicle ahead
        left out, as the native maneuver engine does), with the supervisor's ``du``."""
        met = self.metrics(samples, np.nan_to_num(gap, nan=np.inf), np.nan_to_num(err), dt)
        col = METRICS.index
        for i in range(1, gap.shape[1]):
            e = err[:, i][np.isfinite(err[:, i])]
            met[i, col("max_abs_spacing_error")] = np.max(np.abs(e)) if e.size else 0.0
            met[i, col("sum_sq_spacing_error")] = float(np.sum(e * e))
        if du is not None:
            on = du != 0.0
            onset = on & ~np.vstack([np.zeros((1, on.shape[1]), dtype=np.bool_), on[:-1]])
            met[:, col("interventions")] = onset.sum(axis=0)
            met[:, col("intervention_time")] = on.sum(axis=0) * dt
            met[:, col("max_intervention")] = np.nan_to_num(
                np.nanmax(np.abs(np.where(on, du, 0.0)), axis=0)
            )
        return met
