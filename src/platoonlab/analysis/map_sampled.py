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

import math
from typing import Any

import numpy as np

from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.map_grid import Progress
from platoonlab.analysis.sampled import STABLE_TOL, STRING_TOL, applies, radius
from platoonlab.analysis.sampled_model import lift, spec_of
from platoonlab.config import Config
from platoonlab.errors import AnalysisError, ConfigError

SAMPLED_AXES = ("comms.rate", "controller.rate", "lowlevel.rate", "comms.loss")
"""Axes that make a map sampled."""

SECONDS_PER_POINT = 1.5
"""Estimated cost of one sampled point on the paper's platform (4 vehicles, 2 loaded cores)
[s]: spectral radius, harmonic response and peak search (from the sampled analysis' and the
gains' timings while developing; not yet a dedicated benchmark)."""
SECONDS_PER_MS_POINT = 6.0
"""... and with the mean-square radius and gains added [s]."""
SAMPLED_SECONDS_MAX = 1800.0
"""Largest estimated time of a sampled map [s] (30 minutes)."""


def is_sampled(paths: tuple[str, ...]) -> bool:
    return any(p in SAMPLED_AXES for p in paths)


def check_sampled_grid(config: Config, paths: tuple[str, ...], points: int) -> None:
    """Refuse, before any work, a sampled grid whose estimated time exceeds the cap."""
    with_loss = "comms.loss" in paths
    if not applies(config) and not {"comms.rate", "controller.rate"} & set(paths):
        raise ConfigError(
            "--x, --y: comms.loss is analysed on the sampled loop; the config has no"
            " controller.rate or comms.rate (map a rate axis too, or set one)"
        )
    per = SECONDS_PER_MS_POINT if with_loss else SECONDS_PER_POINT
    per *= (config.n / 4) ** 2
    limit = max(1, int(SAMPLED_SECONDS_MAX / per))
    if points > limit:
        raise ConfigError(
            f"--x, --y: each point of a rate/loss map is a lifted sampled analysis (~{per:.1f} s"
            f" for {config.n} vehicles): at most {limit} points"
            f" ({SAMPLED_SECONDS_MAX / 60:.0f} minutes), got {points}"
        )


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
