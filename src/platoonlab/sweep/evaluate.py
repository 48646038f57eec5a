"""Evaluate a chunk of sweep runs: one batched simulation per platoon structure, one row per run.

A chunk arrives as plain data (the base config as a dict, the runs as tuples), so it can be
shipped to a local process or a Dask worker. The runs of a chunk that share a platoon
structure (:class:`platoonlab.sim.plan.Structure`) are stepped together by
:func:`platoonlab.sim.run_batch`, with metrics accumulated on the fly; trajectories are only
kept when asked. A run whose config is invalid, or whose simulation fails, becomes a row with
its ``error``, so the sweep goes on.

Columns of a row: ``run_id``, ``run_index``, ``repetition``, ``seed``, one column per axis
(its dotted path), then the platoon-level metrics

- ``max_abs_spacing_error`` [m], ``rms_spacing_error`` [m], ``l2_spacing_error`` [m s^0.5]:
  the worst follower's ||e_i||_∞, RMS and ||e_i||_2;
- ``min_gap`` [m], ``max_abs_jerk`` [m/s^3], ``max_abs_accel`` [m/s^2];
- ``amplification_l2``, ``amplification_linf``: max over i >= 2 of ||e_i|| / ||e_{i-1}||;
- ``collided``, ``collision_time`` [s], ``collision_vehicle``;
- ``fallback_time`` [s] and ``fallback_episodes`` summed over the followers;
- ``interventions`` (episodes summed over the followers) and ``max_intervention``
  [m/s^2] (the largest |u_nominal - u|) of the safety supervisor (0 when ``[safety]`` is off;
  :mod:`platoonlab.step.safety`);
- ``max_abs_spacing_error_<i>`` for every follower i;

with ``[[maneuvers]]`` (each such run is simulated on its own by the stepped engine,
:mod:`platoonlab.sim.stepped`; the same columns from its lane-aware gaps, against the
nominal spacing) also ``maneuvers_done`` (how many completed: DONE) and ``maneuver_time``
[s] (the longest from ``start`` to DONE; NaN when one did not complete);

and, with ``analysis = true``, the exact verdicts of :func:`platoonlab.analysis.analyze`:
``string_stable``, ``internally_stable``, ``sufficient_conditions_hold``, ``delay_margin``
[s], ``hinf_max``.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.config import Config, parse
from platoonlab.errors import PlatoonlabError
from platoonlab.modes import VehicleMode
from platoonlab.sim import metrics as sim_metrics

if TYPE_CHECKING:
    from platoonlab.sim.result import SimulationResult

RunTuple = tuple[str, int, dict[str, Any], int, int]

METRICS = (
    "max_abs_spacing_error",
    "rms_spacing_error",
    "l2_spacing_error",
    "min_gap",
    "max_abs_jerk",
    "max_abs_accel",
    "amplification_l2",
    "amplification_linf",
    "collided",
    "collision_time",
    "collision_vehicle",
    "fallback_time",
    "fallback_episodes",
    "interventions",
    "max_intervention",
)
"""Platoon-level metric columns of every row (see the module docstring)."""

FOLLOWER_METRIC = "max_abs_spacing_error_{i}"
"""Per-follower column, for i = 1 .. N-1."""

ANALYSIS_METRICS = (
    "string_stable",
    "internally_stable",
    "sufficient_conditions_hold",
    "delay_margin",
    "hinf_max",
)
"""Columns of the exact analysis, with ``analysis = true``."""


MANEUVER_METRICS = ("maneuvers_done", "maneuver_time")
"""Columns of a sweep whose runs have ``[[maneuvers]]``."""


def metric_columns(vehicles: int, analysis: bool, maneuvers: bool = False) -> tuple[str, ...]:
    """Every metric column of a row of a platoon of ``vehicles`` (leader included)."""
    followers = tuple(FOLLOWER_METRIC.format(i=i) for i in range(1, vehicles))
    extra = (ANALYSIS_METRICS if analysis else ()) + (MANEUVER_METRICS if maneuvers else ())
    return METRICS + followers + extra


UNITS = {
    "max_abs_spacing_error": "m",
    "rms_spacing_error": "m",
    "l2_spacing_error": "m s^0.5",
    "min_gap": "m",
    "max_abs_jerk": "m/s³",
    "max_abs_accel": "m/s²",
    "collision_time": "s",
    "fallback_time": "s",
    "max_intervention": "m/s²",
    "maneuver_time": "s",
    "delay_margin": "s",
    "comms.delay": "s",
    "comms.loss": "-",
    "comms.rate": "Hz",
    "spacing.headway": "s",
    "spacing.standstill": "m",
    "vehicle.tau": "s",
    "controller.kp": "1/s²",
    "controller.kv": "1/s",
    "controller.ka": "-",
    "controller.rate": "Hz",
}
"""Units of the metric and common axis columns, for labels."""


def label(column: str) -> str:
    """``column [unit]`` when the unit is known."""
    unit = UNITS.get(column) or UNITS.get(column.rsplit("_", 1)[0])
    return f"{column} [{unit}]" if unit else column


def _row_head(run: RunTuple) -> dict[str, Any]:
    run_id, index, values, repetition, seed = run
    return {
        "run_id": run_id,
        "run_index": index,
        "repetition": repetition,
        "seed": seed,
        **values,
        "error": None,
    }


def _metrics_row(batch: Any, k: int) -> dict[str, Any]:
    m = batch.metrics[k]  # (N, METRICS)
    names = batch.metric_names
    col = {name: m[:, names.index(name)] for name in names}
    followers = slice(1, None)
    emax = col["max_abs_spacing_error"]
    samples = max(int(batch.samples[k]), 1)
    rms = np.sqrt(col["sum_sq_spacing_error"] / samples)
    l2 = np.sqrt(col["sum_sq_spacing_error"] * batch.dt)
    amp_l2 = [a for a in sim_metrics.amplification(l2) if a is not None]
    amp_inf = [a for a in sim_metrics.amplification(emax) if a is not None]
    row: dict[str, Any] = {
        "max_abs_spacing_error": float(emax[followers].max()),
        "rms_spacing_error": float(rms[followers].max()),
        "l2_spacing_error": float(l2[followers].max()),
        "min_gap": float(col["min_gap"][followers].min()),
        "max_abs_jerk": float(col["max_abs_jerk"].max()),
        "max_abs_accel": float(col["max_abs_accel"].max()),
        "amplification_l2": max(amp_l2) if amp_l2 else np.nan,
        "amplification_linf": max(amp_inf) if amp_inf else np.nan,
        "collided": bool(batch.collision_vehicle[k] >= 0),
        "collision_time": float(batch.collision_time[k]),
        "collision_vehicle": int(batch.collision_vehicle[k]),
        "fallback_time": float(col["fallback_time"][followers].sum()),
        "fallback_episodes": int(col["fallback_episodes"][followers].sum()),
        "interventions": int(col["interventions"][followers].sum()),
        "max_intervention": float(col["max_intervention"][followers].max()),
    }
    for i in range(1, len(emax)):
        row[FOLLOWER_METRIC.format(i=i)] = float(emax[i])
    return row


def _result_row(res: SimulationResult) -> dict[str, Any]:
    """The columns of :func:`_metrics_row` from one run's :class:`SimulationResult` (a
    maneuver run, stepped on its own), and :data:`MANEUVER_METRICS`."""
    vm = res.vehicle_metrics
    fol = vm[1:]
    emax = np.array([0.0] + [m["max_abs_spacing_error"] for m in fol])
    l2 = np.array([0.0] + [m["l2_spacing_error"] for m in fol])
    amp_l2 = [a for a in sim_metrics.amplification(l2) if a is not None]
    amp_inf = [a for a in sim_metrics.amplification(emax) if a is not None]
    first = res.collisions[0] if res.collisions else None
    hit = -1 if first is None or first.get("vehicle") is None else int(first["vehicle"])
    dt = float(res.t[1] - res.t[0]) if len(res.t) > 1 else 0.0
    outcome = res.maneuver_summary().get("maneuvers", [])
    times = [m["done_t"] - m["start"] if m["done"] else np.nan for m in outcome]
    row: dict[str, Any] = {
        "max_abs_spacing_error": float(emax[1:].max()),
        "rms_spacing_error": max(float(m["rms_spacing_error"]) for m in fol),
        "l2_spacing_error": float(l2[1:].max()),
        "min_gap": min(float(m["min_gap"]) for m in fol),
        "max_abs_jerk": max(float(m["max_abs_jerk"]) for m in vm),
        "max_abs_accel": float(np.max(np.abs(res.a))),
        "amplification_l2": max(amp_l2) if amp_l2 else np.nan,
        "amplification_linf": max(amp_inf) if amp_inf else np.nan,
        "collided": first is not None,
        "collision_time": np.nan if first is None else float(first["t"]),
        "collision_vehicle": hit,
        "fallback_time": float(np.sum(res.mode[:, 1:] == VehicleMode.ACC) * dt),
        "fallback_episodes": len(res.fallback),
        "interventions": len(res.interventions),
        "max_intervention": max([float(m.get("max_intervention", 0.0)) for m in fol]),
        "maneuvers_done": int(sum(m["done"] for m in outcome)),
        "maneuver_time": float(max(times)) if times else np.nan,
    }
    for i in range(1, len(emax)):
        row[FOLLOWER_METRIC.format(i=i)] = float(emax[i])
    return row


def _analysis_row(config: Config) -> dict[str, Any]:
    from platoonlab.analysis import analyze

    try:
        report = analyze(config).to_dict()
    except PlatoonlabError as exc:
        return {"analysis_error": str(exc)}
    # A null norm is an unbounded one (the loop is internally unstable).
    norms = [np.inf if e["norm"] is None else float(e["norm"]) for e in report.get("hinf", [])]
    margin = report.get("delay_margin")
    return {
        "string_stable": bool(report["string_stable"]),
        "internally_stable": bool(report["internally_stable"]),
        "sufficient_conditions_hold": bool(report["sufficient_conditions_hold"]),
        "delay_margin": float("inf") if margin is None else float(margin),
        "hinf_max": max(norms) if norms else np.nan,
    }


def evaluate_chunk(payload: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows of every run of the chunk (see the module docstring for the payload)."""
    from platoonlab.sim import from_batch, run_batch
    from platoonlab.sim.plan import structure

    source = Path(payload["source"]) if payload["source"] else None
    base = parse(payload["base"], source=source)
    rows: dict[int, dict[str, Any]] = {}
    groups: dict[Any, list[tuple[int, RunTuple, Config]]] = {}
    for run in payload["runs"]:
        head = _row_head(run)
        try:
            config = base.replace({**run[2], "comms.seed": run[4]})
            key = structure(config)
        except PlatoonlabError as exc:
            head["error"] = str(exc)
            rows[run[1]] = head
            continue
        rows[run[1]] = head
        groups.setdefault(key, []).append((run[1], run, config))

    keep = payload.get("trajectories") is not None
    for members in groups.values():
        configs = [c for _, _, c in members]
        if configs[0].maneuvers:  # the structure includes them: every member has them
            for index, run, config in members:
                _maneuver_run(rows[index], run, config, payload, keep)
            continue
        try:
            batch = run_batch(configs, keep=keep, seeds=[r[4] for _, r, _ in members])
        except PlatoonlabError as exc:
            for index, _, _ in members:
                rows[index]["error"] = str(exc)
            continue
        for k, (index, run, config) in enumerate(members):
            rows[index].update(_metrics_row(batch, k))
            if payload["analysis"]:
                rows[index].update(_analysis_row(config))
            if keep:
                folder = Path(payload["trajectories"])
                folder.mkdir(parents=True, exist_ok=True)
                _write_trajectory(folder, run[0], from_batch(config, batch, k))
    return [rows[k] for k in sorted(rows)]


def _maneuver_run(
    row: dict[str, Any], run: RunTuple, config: Config, payload: dict[str, Any], keep: bool
) -> None:
    """Simulate one maneuver run on its own (the stepped engine) into ``row``."""
    from platoonlab.sim import simulate

    try:
        res = simulate(config)
    except PlatoonlabError as exc:
        row["error"] = str(exc)
        return
    row.update(_result_row(res))
    if payload["analysis"]:
        row.update(_analysis_row(config))
    if keep:
        _write_trajectory(Path(payload["trajectories"]), run[0], res)


def _write_trajectory(folder: Path, run_id: str, res: SimulationResult) -> None:
    """``<run_id>.parquet`` in ``folder``, whole or not at all (written aside, renamed)."""
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{run_id}.parquet.tmp"
    res.to_frame().to_parquet(tmp, index=False)
    tmp.replace(folder / f"{run_id}.parquet")
