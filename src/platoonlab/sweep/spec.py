"""Sweep files: a base config and axes by dotted path, planned into a list of runs.

A sweep file (TOML)::

    base = "paper_tpf.toml"          # relative to the sweep file
    repetitions = 20                 # Monte-Carlo repetitions of every point (seeds differ)
    seed = 1                         # seeds every random draw of the sweep
    analysis = true                  # add the exact analysis verdicts to every row

    [axes]
    "controller.kp" = { start = 0.05, stop = 0.5, num = 10 }      # grid (linspace)
    "comms.loss" = [0.0, 0.1, 0.2]                                 # list
    "comms.delay" = { dist = "uniform", low = 0.0, high = 0.2, samples = 50 }  # random

    [fixed]                          # optional: changes to the base every run shares
    "comms.jitter" = { dist = "uniform", max = 0.0 }   # (a table: an axis holds scalars)

    [plot]
    metric = "max_abs_spacing_error"
    x = "controller.kp"
    y = "comms.loss"                 # optional: a heatmap instead of curves

Grid and list axes form a Cartesian product; random axes are drawn jointly (all with the
same ``samples``) and crossed with the product; each point is repeated ``repetitions`` times
with ``comms.seed`` drawn from ``seed``. Every run has a stable ``run_id`` (a hash of its
values), so a sweep resumes where it stopped.

Everything is checked before a run starts: numbers must be finite, the plan may hold at most
:data:`MAX_RUNS` runs (counted before anything is drawn or allocated), and the ``[plot]``
metric must be a column the runs will have.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, FiniteFloat, ValidationError, model_validator

from platoonlab.config import Config, format_validation, load_config
from platoonlab.errors import ConfigError
from platoonlab.sweep.evaluate import ANALYSIS_METRICS, metric_columns
from platoonlab.sweep.plan import Run, RunPlan, duplicates

MAX_RUNS = 1_000_000
"""Most runs one sweep may plan. Runs are made as the executor asks for them
(:class:`~platoonlab.sweep.plan.RunPlan`), but the finished run ids and the merged table
are held in memory (a few hundred bytes per run: some 0.5 GB at the limit). At the lockstep
kernel's ~8e7 vehicle-steps/s/core (``bench/bench_sim.py``) a million runs of the paper's
60 s, 4-vehicle scenario are minutes of work on two cores; split larger studies."""


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class GridAxis(_Section):
    start: FiniteFloat
    stop: FiniteFloat
    num: int = Field(ge=1)


class RandomAxis(_Section):
    dist: Literal["uniform", "normal", "loguniform"]
    low: FiniteFloat | None = None
    high: FiniteFloat | None = None
    mean: FiniteFloat | None = None
    std: FiniteFloat | None = Field(default=None, ge=0)
    samples: int = Field(ge=1)

    @model_validator(mode="after")
    def _check(self) -> RandomAxis:
        if self.dist in ("uniform", "loguniform"):
            if self.low is None or self.high is None or not self.low < self.high:
                raise ValueError(f"low: {self.dist!r} needs low < high")
            if self.dist == "loguniform" and self.low <= 0:
                raise ValueError(f"low: 'loguniform' needs low > 0, got {self.low}")
        elif self.mean is None or self.std is None:
            raise ValueError("mean: 'normal' needs mean and std")
        return self


Axis = GridAxis | RandomAxis | list[Any]
"""A grid, random draws, or a list of values (finite numbers, booleans, strings)."""

AXIS_SHAPES = (
    "a list of values, a grid table {start, stop, num} or a random table {dist, ..., samples}"
)


def _parse_axis(path: str, raw: Any) -> Axis:
    """Validate one axis by its shape, so an error names that shape's fields only."""
    where = f"axes.{path}"
    if isinstance(raw, list):
        for i, value in enumerate(raw):
            if isinstance(value, float) and not math.isfinite(value):
                raise ConfigError(f"{where}[{i}]: must be a finite number, got {value!r}")
            if not isinstance(value, bool | int | float | str):
                raise ConfigError(
                    f"{where}[{i}]: must be a number, true/false or a string, got {value!r}"
                )
        return list(raw)
    if not isinstance(raw, dict):
        raise ConfigError(f"{where}: an axis is {AXIS_SHAPES}, got {raw!r}")
    model: type[GridAxis | RandomAxis] = RandomAxis if "dist" in raw else GridAxis
    try:
        return model.model_validate(raw)
    except ValidationError as exc:
        raise format_validation(exc, where) from None


class PlotSection(_Section):
    metric: str
    x: str
    y: str | None = None


class SweepFile(_Section):
    base: str
    repetitions: int = Field(default=1, ge=1)
    seed: int = 0
    analysis: bool = False
    axes: dict[str, Any]  # each checked by _parse_axis
    fixed: dict[str, Any] = Field(default_factory=dict)  # dotted path -> value, on the base
    plot: PlotSection | None = None


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: the base config, the axes and the planned runs."""

    source: Path | None
    base: Config
    axes: dict[str, list[Any]]
    random_axes: tuple[str, ...]
    repetitions: int
    seed: int
    analysis: bool
    plot: PlotSection | None
    runs: RunPlan

    def config_for(self, run: Run) -> Config:
        """The full config of one run."""
        return self.base.replace({**run.values, "comms.seed": run.seed})

    def to_dict(self) -> dict[str, Any]:
        return {
            "base": str(self.base.source) if self.base.source else None,
            "axes": self.axes,
            "repetitions": self.repetitions,
            "seed": self.seed,
            "analysis": self.analysis,
            "runs": len(self.runs),
        }

    @property
    def fingerprint(self) -> str:
        """A hash of everything that decides the runs' results: two sweeps with the same
        fingerprint plan the same runs with the same seeds, so one may resume the other."""
        plan = {
            "base": self.base.to_dict(),
            "axes": self.axes,
            "repetitions": self.repetitions,
            "seed": self.seed,
            "analysis": self.analysis,
        }
        text = json.dumps(plan, sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def _axis_size(axis: GridAxis | RandomAxis | list[Any]) -> int:
    if isinstance(axis, GridAxis):
        return axis.num
    if isinstance(axis, RandomAxis):
        return axis.samples
    return len(axis)


def _axis_values(path: str, axis: GridAxis | RandomAxis | list[Any], rng: Any) -> list[Any]:
    if isinstance(axis, GridAxis | RandomAxis):
        with np.errstate(all="ignore"):
            draws = _draw(axis, rng)
        if not np.isfinite(draws).all():
            raise ConfigError(f"axes.{path}: the values overflow (not finite); narrow the range")
        return [float(x) for x in draws]
    if not axis:
        raise ConfigError(f"axes.{path}: the axis is empty")
    return list(axis)


def _draw(axis: GridAxis | RandomAxis, rng: Any) -> Any:
    if isinstance(axis, GridAxis):
        return np.linspace(axis.start, axis.stop, axis.num)
    if axis.dist == "uniform":
        return rng.uniform(axis.low, axis.high, axis.samples)
    if axis.dist == "loguniform":
        low, high = float(axis.low or 0.0), float(axis.high or 0.0)  # set: checked above
        return np.exp(rng.uniform(np.log(low), np.log(high), axis.samples))
    return rng.normal(axis.mean, axis.std, axis.samples)


def _count(parsed: dict[str, Axis], repetitions: int) -> int:
    """How many runs the axes plan, from their sizes alone (nothing drawn yet)."""
    grid = [_axis_size(a) for a in parsed.values() if not isinstance(a, RandomAxis)]
    samples = {a.samples for a in parsed.values() if isinstance(a, RandomAxis)}
    if len(samples) > 1:
        raise ConfigError(f"axes: random axes must have the same 'samples', got {sorted(samples)}")
    points = math.prod(grid) * (samples.pop() if samples else 1)
    total = points * repetitions
    if total > MAX_RUNS:
        sizes = " x ".join(str(_axis_size(a)) for a in parsed.values())
        raise ConfigError(
            f"the sweep plans {total} runs ({points} points [{sizes}] x {repetitions}"
            f" repetitions); at most {MAX_RUNS} in one sweep: split it or lower repetitions"
        )
    return total


def _check_plot(doc: SweepFile, base: Config, axes: dict[str, list[Any]]) -> None:
    """Raise before any run when ``[plot]`` names a column the results will not have."""
    if doc.plot is None:
        return
    for name in (doc.plot.x, doc.plot.y):
        if name is not None and name not in axes:
            raise ConfigError(f"plot: {name!r} is not an axis of the sweep")
    metric = doc.plot.metric
    counts = [v for v in axes.get("platoon.vehicles", ()) if isinstance(v, int)]
    vehicles = max([base.n, *counts])
    man = bool(base.maneuvers)
    columns = {*metric_columns(vehicles, True, man), *axes, "repetition", "seed"}
    if metric not in columns:
        known = ", ".join(metric_columns(base.n, doc.analysis, man))
        raise ConfigError(f"plot.metric: no metric {metric!r} (known: {known})")
    if metric in ANALYSIS_METRICS and not doc.analysis:
        raise ConfigError(f"plot.metric: {metric!r} needs analysis = true")


def parse_sweep(data: dict[str, Any], source: Path | None = None) -> SweepSpec:
    """Validate a sweep document and plan its runs."""
    try:
        doc = SweepFile.model_validate(data)
    except ValidationError as exc:
        raise format_validation(exc) from None
    if not doc.axes:
        raise ConfigError("axes: a sweep needs at least one axis")
    parsed = {path: _parse_axis(path, raw) for path, raw in doc.axes.items()}
    total = _count(parsed, doc.repetitions)
    base_path = Path(doc.base)
    if not base_path.is_absolute() and source is not None:
        base_path = source.parent / base_path
    try:
        base = load_config(base_path)
    except ConfigError as exc:
        raise ConfigError(f"base: {exc}") from None
    if doc.fixed:  # changes to the base that every run shares (tables allowed, unlike axes)
        try:
            base = base.replace(doc.fixed)
        except ConfigError as exc:
            raise ConfigError(f"fixed: {exc}") from None

    rng = np.random.default_rng(doc.seed)
    axes: dict[str, list[Any]] = {}
    random_axes: list[str] = []
    for path, axis in parsed.items():
        values = _axis_values(path, axis, rng)
        axes[path] = values
        if isinstance(axis, RandomAxis):
            random_axes.append(path)
        _check_path(base, path, values[0])
    _check_plot(doc, base, axes)

    grid_paths = [p for p in axes if p not in random_axes]
    for path in grid_paths:
        if duplicates(axes[path]):
            raise ConfigError(f"axes.{path}: the sweep repeats a point (duplicate values)")
    samples = {p: axes[p] for p in random_axes}
    if samples and duplicates(list(zip(*samples.values(), strict=True))):
        raise ConfigError("axes: the sweep repeats a point (two equal random samples)")
    seeds = np.random.default_rng([doc.seed, 0x5EED]).integers(0, 2**31 - 1, size=total)
    runs = RunPlan({p: axes[p] for p in grid_paths}, samples, doc.repetitions, seeds)
    return SweepSpec(
        source=source,
        base=base,
        axes=axes,
        random_axes=tuple(random_axes),
        repetitions=doc.repetitions,
        seed=doc.seed,
        analysis=doc.analysis,
        plot=doc.plot,
        runs=runs,
    )


def _check_path(base: Config, path: str, value: Any) -> None:
    """Raise a one-line error when ``path`` does not name a field of the config."""
    if path == "comms.seed":
        raise ConfigError("axes.comms.seed: seeds come from 'seed' and 'repetitions'")
    try:
        base.replace({path: value})
    except ConfigError as exc:
        if "unknown key" in str(exc) or "is not a table" in str(exc):
            raise ConfigError(f"axes.{path}: unknown config path") from None
        raise ConfigError(f"axes.{path}: {exc}") from None


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such sweep file")
    text = p.read_text(encoding="utf-8")
    if not text.strip():
        raise ConfigError(f"{p}: the sweep file is empty")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from None
    return parse_sweep(data, source=p.resolve())
