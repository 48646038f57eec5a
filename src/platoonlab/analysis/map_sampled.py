"""Sampled and mean-square verdicts over a map's grid, for rate and loss axes.

When a map's axis is a rate (``comms.rate``, ``controller.rate``, ``lowlevel.rate``) or the
Bernoulli loss (``comms.loss``), the loop the simulator runs is the sampled one, so each
point gets ``analyze``'s sampled verdicts (:mod:`platoonlab.analysis.sampled`): internal
stability (spectral radius of the followers' monodromy < 1) and sampled string stability
(criterion ``error``: every ``sup |E_i/E_{i-1}|`` <= 1 below π/T_H; ``position`` too);
with a loss axis also the mean-square ones (:mod:`platoonlab.analysis.mean_square`):
``ms stable`` (ρ₂ < 1) and ``ms string stable`` (every mean-square spacing gain <= 1).
The delay and gain margins of ``analyze`` are not part of a map point (they are scans).
Each point is a full lifted analysis, so the grid is capped (:func:`check_sampled_grid`).
"""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.map_grid import Progress
from platoonlab.analysis.sampled import STABLE_TOL, STRING_TOL, applies, radius
from platoonlab.analysis.sampled_model import lift, spec_of, timing
from platoonlab.config import Config
from platoonlab.errors import AnalysisError, ConfigError

SAMPLED_AXES = ("comms.rate", "controller.rate", "lowlevel.rate", "comms.loss")
"""Axes that make a map sampled."""

SECONDS_PER_MS_POINT = 20.0
"""Fixed cost of one point of a map with a loss axis (spectral radius, harmonic response,
mean-square radius and gains with their peak search) on the paper's platform (4 vehicles)
[s]; a point costs ``SECONDS_PER_MS_POINT + SECONDS_PER_MS_STEP L``, L the base steps of
its hyperperiod (1 at 10 Hz beacons, 2 at 5 and 20 Hz, 5 at 2 Hz, 50-100 at most rates
whose period is not commensurate with the 0.1 s controller on the 0.01 s grid).

Measured, CPU time (``time`` user, ``time.process_time()``) on examples/paper_tpf_platform.toml,
one process on the 2-core development machine shared by ~6 jobs (load 6-11), 2026-12-16:
``platoonlab map examples/paper_tpf_platform.toml --x comms.rate=10:20:2
--y comms.loss=0:0.5:4``: 192 s user for 8 points (L = 1 and 2), 24 s per point;
:func:`sampled_point` alone at ``comms.loss = 0.25``: 7.9 s at 5 Hz (L = 2), 12.2 s at 2 Hz
(L = 5). The cost is not L alone: the gains' fixed point (GMRES) takes more iterations as
the loop's radius nears 1 (20 Hz: ρ = 0.993 per 0.1 s), so the fixed part is set from the
slow 10/20 Hz points (the safe side for the others) and the step part from the 2/5 Hz
pair."""
SECONDS_PER_MS_STEP = 1.4
"""... and per base step of the hyperperiod [s]. A 50-step point (8 Hz) had used over 3.5
minutes of CPU unfinished in the same conditions, against 90 s from the line: for long
hyperperiods the estimate is a lower bound, so such a map is refused sooner, not later."""
SECONDS_PER_POINT = 4.0
"""The same without a loss axis (the sampled verdicts only) [s]: fixed part; the profile
of the 2 Hz point gives the sampled part 21 % of the whole (2.9 of 13.5 s) ..."""
SECONDS_PER_STEP = 0.3
"""... and per base step [s]: the same share of SECONDS_PER_MS_STEP."""
SAMPLED_SECONDS_MAX = 1800.0
"""Largest estimated time of a sampled map [s] (30 minutes)."""


def is_sampled(paths: tuple[str, ...]) -> bool:
    return any(p in SAMPLED_AXES for p in paths)


def _steps(config: Config, update: dict[str, float]) -> int:
    """Base steps of the hyperperiod at a grid point (its rates fix it; the loss only
    through a lossy continuous link, which forces the dt grid)."""
    try:
        return timing(spec_of(config.replace(update)), fine_links=True, followers=True).steps
    except AnalysisError as exc:
        where = ", ".join(f"{p} = {v:g}" for p, v in update.items())
        raise ConfigError(f"--x, --y: at {where}: {exc}") from None


def estimate_seconds(config: Config, axes: dict[str, np.ndarray]) -> float:
    """Estimated time of the map over ``axes`` (path -> values) [s]: every point's fixed
    cost plus its hyperperiod's steps, scaled by the state size (cubic in the vehicles:
    matrix products; measured at 4 vehicles only)."""
    with_loss = "comms.loss" in axes
    fixed, per_step = (
        (SECONDS_PER_MS_POINT, SECONDS_PER_MS_STEP) if with_loss else
        (SECONDS_PER_POINT, SECONDS_PER_STEP)
    )  # fmt: skip
    scale = (config.n / 4) ** 3
    points = math.prod(v.size for v in axes.values())
    if points * fixed * scale > SAMPLED_SECONDS_MAX:  # over the cap whatever the steps
        return points * fixed * scale
    rates = [p for p in axes if p != "comms.loss"]
    base = {"comms.loss": float(np.max(axes["comms.loss"]))} if with_loss else {}
    repeat = points // math.prod(axes[p].size for p in rates) if rates else points
    steps = 0
    for combo in itertools.product(*(axes[p] for p in rates)):
        update = {**base, **{p: float(v) for p, v in zip(rates, combo, strict=True)}}
        steps += _steps(config, update) * repeat
    if not rates:
        steps = _steps(config, base) * points
    return (points * fixed + steps * per_step) * scale


def check_sampled_grid(config: Config, axes: dict[str, np.ndarray]) -> float:
    """Refuse, before any work, a sampled grid whose estimated time exceeds the cap;
    returns the estimate [s]."""
    paths = tuple(axes)
    if not applies(config) and not {"comms.rate", "controller.rate"} & set(paths):
        raise ConfigError(
            "--x, --y: comms.loss is analysed on the sampled loop; the config has no"
            " controller.rate or comms.rate (map a rate axis too, or set one)"
        )
    points = math.prod(v.size for v in axes.values())
    seconds = estimate_seconds(config, axes)
    if seconds > SAMPLED_SECONDS_MAX:
        raise ConfigError(
            f"--x, --y: each point of a rate/loss map is a lifted sampled analysis: {points}"
            f" points for {config.n} vehicles are estimated at {seconds / 60:.0f} minutes,"
            f" more than the {SAMPLED_SECONDS_MAX / 60:.0f} allowed (rates with a short"
            " hyperperiod beside the other loops are the cheapest, e.g. 2, 5, 10, 20 Hz"
            " beside a 10 Hz controller)"
        )
    return seconds


def sampled_point(config: Config, with_loss: bool) -> dict[str, float | bool]:
    """The sampled (and mean-square) verdicts of one config, as ``analyze`` gives them."""
    from platoonlab.analysis.mean_square import mean_square

    spec = spec_of(config)
    rho = radius(spec)
    out: dict[str, float | bool] = {"spectral_radius": rho, "stable": rho <= 1.0 - STABLE_TOL}
    err = pos = math.nan
    if out["stable"]:
        norms = sr.sampled_norms(sr.Harmonic.of(lift(spec)))
        pos = 1.0 - float(np.max(norms.position.norm))
        err = 1.0 - float(np.max(norms.spacing.norm)) if config.n >= 3 else math.inf
    out["error"], out["position"] = err, pos
    out["string_stable"] = bool(out["stable"]) and err >= -STRING_TOL
    if with_loss:
        ms = mean_square(config, full=False)
        out["ms_radius"] = ms.second_moment_radius
        out["ms_stable"] = ms.stable
        out["ms_string_stable"] = bool(ms.string_stable)
    return out


def sampled_grid(
    config: Config,
    points: list[dict[str, float]],
    shape: tuple[int, int],
    with_loss: bool,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Every point's :func:`sampled_point` (row-major), as :class:`StabilityMap` fields."""
    size = shape[0] * shape[1]
    keys = ["spectral_radius", "error", "position"] + (["ms_radius"] if with_loss else [])
    vals = {k: np.full(size, np.nan) for k in keys}
    flags = {k: np.zeros(size, dtype=bool) for k in ("stable", "string_stable", "ms_stable",
                                                       "ms_string_stable")}  # fmt: skip
    for k, update in enumerate(points):
        try:
            pt = sampled_point(config.replace(update), with_loss)
        except AnalysisError as exc:
            where = ", ".join(f"{p} = {v:g}" for p, v in update.items())
            raise ConfigError(f"--x, --y: at {where}: {exc}") from None
        for key in keys:
            vals[key][k] = float(pt[key])
        for key, arr in flags.items():
            arr[k] = bool(pt.get(key, False))
        if progress is not None:
            progress("sampled analysis of each point", k + 1, size)
    error = vals["error"].reshape(shape)
    position = vals["position"].reshape(shape)
    nan = np.full(shape, np.nan)
    return {
        "internally_stable": flags["stable"].reshape(shape),
        "string_margin": error,
        "margins": {
            "error": error,
            "position": position,
            "paper": nan,
            "all": np.fmin(error, position),
        },
        "delay_margin": nan,
        "sufficient": np.zeros(shape, dtype=bool),
        "r": (),
        "spectral_radius": vals["spectral_radius"].reshape(shape),
        "ms_radius": vals["ms_radius"].reshape(shape) if with_loss else None,
        "ms_stable": flags["ms_stable"].reshape(shape) if with_loss else None,
        "ms_string_stable": flags["ms_string_stable"].reshape(shape) if with_loss else None,
    }
