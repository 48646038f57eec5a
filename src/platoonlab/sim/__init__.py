"""Simulation: the compiled, batched engine, its result object and metrics.

``simulate(config) -> SimulationResult`` runs one config (``simulate(config, leader=...)``
with the leader's command given as an object, :mod:`platoonlab.sim.leader`);
``engine.run_batch(configs)`` steps many runs of one platoon structure at once and
accumulates their metrics on the fly.
A result's ``mode`` holds :class:`~platoonlab.modes.VehicleMode` codes, the bags' codes.
"""

from __future__ import annotations

import numpy as np

from platoonlab.config import Config
from platoonlab.modes import VehicleMode
from platoonlab.sim import metrics
from platoonlab.sim.engine import BatchResult, run_batch, run_plan
from platoonlab.sim.leader import LeaderInput
from platoonlab.sim.plan import build
from platoonlab.sim.result import MODE_NAMES, SimulationResult
from platoonlab.step.gapcheck import detection_events

__all__ = [
    "MODE_NAMES",
    "BatchResult",
    "LeaderInput",
    "SimulationResult",
    "VehicleMode",
    "run_batch",
    "simulate",
]


def simulate(config: Config, leader: LeaderInput | None = None) -> SimulationResult:
    """Simulate ``config`` (a batch of one) and return its :class:`SimulationResult`.

    ``leader``: the leader's command u_0 on the simulation grid and its brake-to-stop
    (:class:`~platoonlab.sim.leader.LeaderInput`, e.g. a
    :class:`~platoonlab.scenario.LeaderProfile`), replacing ``[[leader.segments]]``; a
    profile that does not fit the config's grid raises :class:`~platoonlab.errors.InputError`.
    A config with ``[[maneuvers]]`` runs in the stepped engine (:mod:`platoonlab.sim.stepped`).
    """
    if config.maneuvers:
        from platoonlab.sim.stepped import simulate_maneuvers

        return simulate_maneuvers(config, leader)
    structure, plan, _ = build([config], leaders=None if leader is None else [leader])
    batch = run_plan(structure, plan, keep=True)
    return from_batch(config, batch, 0)


def from_batch(config: Config, batch: BatchResult, run: int) -> SimulationResult:
    """The :class:`SimulationResult` of run ``run`` of a batch that kept trajectories."""
    if (
        batch.p is None
        or batch.v is None
        or batch.a is None
        or batch.u is None
        or batch.mode is None
    ):
        raise ValueError("the batch did not keep trajectories (run_batch(..., keep=True))")
    samples = int(batch.samples[run])
    t = batch.t[:samples]
    p, v = batch.p[run, :samples], batch.v[run, :samples]
    length = np.array([veh.length for veh in config.vehicles])
    h = np.array([veh.headway for veh in config.vehicles])
    d = np.array([veh.standstill for veh in config.vehicles])
    gap = np.full_like(p, np.nan)
    gap[:, 1:] = p[:, :-1] - p[:, 1:] - length[:-1]
    err = gap - (h * v + d)
    mode = batch.mode[run, :samples]
    du = None if batch.du is None else batch.du[run, :samples]
    return SimulationResult(
        config=config,
        t=t,
        p=p,
        v=v,
        a=batch.a[run, :samples],
        u=batch.u[run, :samples],
        gap=gap,
        spacing_error=err,
        mode=mode,
        collisions=metrics.collisions(t, gap),
        fallback=metrics.fallback_episodes(t, mode),
        stopped_early=samples < len(batch.t),
        vehicle_metrics=metrics.vehicle_metrics(
            batch.metrics[run], samples, batch.dt, safety=du is not None
        ),
        safety_departure=du,
        interventions=[] if du is None else metrics.interventions(t, du, batch.dt),
        detections=None
        if batch.detections is None
        else detection_events(config, batch.detections[run]),
    )
