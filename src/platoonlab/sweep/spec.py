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

    [plot]
    metric = "max_abs_spacing_error"
    x = "controller.kp"
    y = "comms.loss"                 # optional: a heatmap instead of curves

Grid and list axes form a Cartesian product; random axes are drawn jointly (all with the
same ``samples``) and crossed with the product; each point is repeated ``repetitions`` times
with ``comms.seed`` drawn from ``seed``. Every run has a stable ``run_id`` (a hash of its
values), so a sweep resumes where it stopped.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from platoonlab.config import Config, _validation, load_config
from platoonlab.errors import ConfigError


class _Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


class GridAxis(_Section):
    start: float
    stop: float
    num: int = Field(ge=1)


class RandomAxis(_Section):
    dist: Literal["uniform", "normal", "loguniform"]
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = Field(default=None, ge=0)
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


Scalar = float | int | bool | str
Axis = Annotated[GridAxis | RandomAxis | list[Scalar], Field(union_mode="left_to_right")]


class PlotSection(_Section):
    metric: str
    x: str
    y: str | None = None


class SweepFile(_Section):
    base: str
    repetitions: int = Field(default=1, ge=1)
    seed: int = 0
    analysis: bool = False
    axes: dict[str, Axis]
    plot: PlotSection | None = None


@dataclass(frozen=True)
class Run:
    """One point of the sweep: the values of every axis and its repetition."""

    run_id: str
    index: int
    values: dict[str, Any]
    repetition: int
    seed: int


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
    runs: tuple[Run, ...]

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


def _axis_values(path: str, axis: GridAxis | RandomAxis | list[Any], rng: Any) -> list[Any]:
    if isinstance(axis, GridAxis):
        return [float(x) for x in np.linspace(axis.start, axis.stop, axis.num)]
    if isinstance(axis, RandomAxis):
        if axis.dist == "uniform":
            draws = rng.uniform(axis.low, axis.high, axis.samples)
        elif axis.dist == "loguniform":
            low, high = float(axis.low or 0.0), float(axis.high or 0.0)  # set: checked above
            draws = np.exp(rng.uniform(np.log(low), np.log(high), axis.samples))
        else:
            draws = rng.normal(axis.mean, axis.std, axis.samples)
        return [float(x) for x in draws]
    if not axis:
        raise ConfigError(f"axes.{path}: the axis is empty")
    return list(axis)


def _run_id(values: dict[str, Any], repetition: int) -> str:
    text = json.dumps({"values": values, "repetition": repetition}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def parse_sweep(data: dict[str, Any], source: Path | None = None) -> SweepSpec:
    """Validate a sweep document and plan its runs."""
    try:
        doc = SweepFile.model_validate(data)
    except ValidationError as exc:
        raise _validation(exc) from None
    if not doc.axes:
        raise ConfigError("axes: a sweep needs at least one axis")
    base_path = Path(doc.base)
    if not base_path.is_absolute() and source is not None:
        base_path = source.parent / base_path
    try:
        base = load_config(base_path)
    except ConfigError as exc:
        raise ConfigError(f"base: {exc}") from None

    rng = np.random.default_rng(doc.seed)
    axes: dict[str, list[Any]] = {}
    random_axes: list[str] = []
    for path, axis in doc.axes.items():
        values = _axis_values(path, axis, rng)
        axes[path] = values
        if isinstance(axis, RandomAxis):
            random_axes.append(path)
        _check_path(base, path, values[0])
    sizes = {len(axes[p]) for p in random_axes}
    if len(sizes) > 1:
        raise ConfigError(f"axes: random axes must have the same 'samples', got {sorted(sizes)}")
    for name in (doc.plot.x, doc.plot.y) if doc.plot else ():
        if name is not None and name not in axes:
            raise ConfigError(f"plot: {name!r} is not an axis of the sweep")

    grid_paths = [p for p in axes if p not in random_axes]
    grid = list(itertools.product(*(axes[p] for p in grid_paths)))
    samples = list(zip(*(axes[p] for p in random_axes), strict=True)) if random_axes else [()]
    seeds = np.random.default_rng([doc.seed, 0x5EED]).integers(
        0, 2**31 - 1, size=len(grid) * len(samples) * doc.repetitions
    )
    runs: list[Run] = []
    for point in itertools.product(grid, samples):
        assignment = dict(zip(grid_paths, point[0], strict=True))
        assignment.update(dict(zip(random_axes, point[1], strict=True)))
        for rep in range(doc.repetitions):
            k = len(runs)
            runs.append(
                Run(
                    run_id=_run_id(assignment, rep),
                    index=k,
                    values=assignment,
                    repetition=rep,
                    seed=int(seeds[k]),
                )
            )
    ids = {r.run_id for r in runs}
    if len(ids) != len(runs):
        raise ConfigError("axes: the sweep repeats a point (duplicate values in a list axis?)")
    return SweepSpec(
        source=source,
        base=base,
        axes=axes,
        random_axes=tuple(random_axes),
        repetitions=doc.repetitions,
        seed=doc.seed,
        analysis=doc.analysis,
        plot=doc.plot,
        runs=tuple(runs),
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
