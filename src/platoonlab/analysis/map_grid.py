"""Every string criterion over a map's grid: closed form on homogeneous MPF, else point-wise.

``platoonlab map`` shades one criterion (:mod:`platoonlab.analysis.criteria`) and keeps the
others visible, so every criterion's relative margin ``1 - norm/bound`` is computed at every
grid point, with the definitions ``analyze`` uses (the whole platoon, every follower):

- homogeneous MPF platoon of the linear law: the vectorised closed form of
  :mod:`platoonlab.analysis.mpf_batch`, in two passes. The screen (coarse frequency grid)
  gives each norm a lower bound, so a margin it finds below zero is truly below zero; only
  the points where some criterion could hold are evaluated again exactly (dense grid, golden
  refinement, the ω -> ∞ limit). Every verdict is therefore the exact one; the colour of a
  point that fails every criterion is the screen's (a lower bound of its excess).
- any other platoon: the general interconnection analysis
  (:func:`platoonlab.analysis.analyze`) point by point, and its criteria's verdicts.

Only the ``paper`` criterion has a second reading: the paper analyses the design r alone
(the vehicles with ``r_i = r``), so ``map --criterion paper`` shades that unless
``--every-vehicle``; its internal stability, delay margin and Theorem 1 + 2 region then cover
the same vehicles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import numpy as np
import numpy.typing as npt

from platoonlab.analysis import conditions as cond
from platoonlab.analysis.criteria import StringCriterion, verdicts
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.mpf_batch import Batch, BatchVerdicts, evaluate
from platoonlab.analysis.params import LoopParams, loop_params
from platoonlab.config import Config

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]
Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: grid points done of the stage's total."""

CRITERIA = (StringCriterion.ERROR, StringCriterion.POSITION, StringCriterion.PAPER)
"""The single criteria; ``all`` is their minimum."""

CHUNK = 2048  # grid points per vectorised evaluation (bounds the frequency arrays' memory)
STRING_TOL = 1e-9  # a relative margin >= -STRING_TOL holds, as in criteria.py [-]


def design_r(config: Config) -> int:
    """The platoon's design r: the largest r_i of its followers."""
    return max(len(config.topology.predecessors(i)) for i in range(1, config.n))


def r_values(config: Config, every_vehicle: bool) -> tuple[int, ...]:
    """The distinct r_i of the followers; only the design r (the largest) unless asked."""
    rs = sorted({len(config.topology.predecessors(i)) for i in range(1, config.n)})
    return tuple(rs) if every_vehicle else tuple(rs[-1:])


def _chunked(
    b: dict[str, FloatArray],
    mask: BoolArray,
    config: Config,
    exact: bool,
    stage: str,
    progress: Progress | None,
) -> tuple[dict[str, FloatArray], FloatArray]:
    """Relative margins of every criterion (flat, ``-inf`` where unstable) at ``mask``, and
    the paper's ``r_i max_l ||H_l||∞`` per follower (flat x (N-1)); ``nan`` elsewhere."""
    size = mask.size
    where = np.flatnonzero(mask)
    margins = {c.value: np.full(size, np.nan) for c in (*CRITERIA, StringCriterion.ALL)}
    paper = np.full((size, config.n - 1), np.nan)
    for start in range(0, where.size, CHUNK):
        idx = where[start : start + CHUNK]
        batch = Batch.of(
            **{k: v[idx] for k, v in b.items()},
            n=config.n,
            r=design_r(config),
            delay_own_state=config.controller.delay_own_state,
        )
        with np.errstate(all="ignore"):
            v: BatchVerdicts = evaluate(batch, exact=exact)
        for name, m in v.margins().items():
            margins[name][idx] = m
        paper[idx] = v.paper
        if progress is not None:
            progress(stage, min(start + CHUNK, where.size), where.size)
    return margins, paper


def closed_form(
    config: Config,
    grid: dict[str, FloatArray],
    criterion: StringCriterion,
    every_vehicle: bool,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Every criterion's exact verdict over ``grid`` (loop-parameter name -> 2-D values)."""
    base = loop_params(config, config.n - 1)
    values: dict[str, Any] = {
        "tau": base.tau,
        "kp": base.kp,
        "kv": base.kv,
        "ka": base.ka,
        "h": base.h,
        "delay": base.delay,
    }
    values.update(grid)
    shape = np.broadcast_shapes(*(np.shape(v) for v in values.values()))
    b = {k: np.broadcast_to(np.asarray(v, dtype=np.float64), shape) for k, v in values.items()}
    own = config.controller.delay_own_state
    design_only = criterion is StringCriterion.PAPER and not every_vehicle
    rs = r_values(config, not design_only)
    stable = np.ones(shape, dtype=bool)
    dmargin = np.full(shape, np.inf)
    sufficient = np.ones(shape, dtype=bool)
    for r in rs:
        loop = loop_stability(**b, r=r, delay_own_state=own)
        stable &= loop.stable
        dmargin = np.minimum(dmargin, loop.delay_margin)
        # The conditions are plain arithmetic, so they evaluate elementwise on arrays.
        params = LoopParams(**cast(dict[str, Any], b), r=r, delay_own_state=own)
        for c in cond.all_conditions(params):
            sufficient &= np.asarray(c.holds, dtype=bool)
    flat = {k: np.ascontiguousarray(v).ravel() for k, v in b.items()}
    everywhere = np.ones(stable.size, dtype=bool)
    screen, paper = _chunked(flat, everywhere, config, False, "screening", progress)
    hope = np.zeros(stable.size, dtype=bool)
    for m in screen.values():
        hope |= m >= -STRING_TOL
    exact, paper_exact = _chunked(flat, hope, config, True, "exact norms", progress)
    margins: dict[str, FloatArray] = {}
    for name, screened in screen.items():
        m = np.where(hope, exact[name], screened)
        margins[name] = np.where(np.isneginf(m), np.nan, m).reshape(shape)
    paper = np.where(hope[:, None], paper_exact, paper)
    if design_only:  # the paper's reading: the vehicles with r_i = r only
        r = design_r(config)
        cols = [i - 1 for i in range(1, config.n) if min(r, i) == r]
        margins_paper = 1.0 - paper[:, cols].max(axis=1).reshape(shape)
        chosen = np.where(stable, margins_paper, np.nan)
    else:
        chosen = margins[criterion.value]
    return {
        "internally_stable": stable,
        "string_margin": chosen,
        "margins": margins,
        "delay_margin": dmargin,
        "sufficient": sufficient,
        "r": rs,
    }


def point_wise(
    config: Config,
    points: list[dict[str, float]],
    shape: tuple[int, int],
    criterion: StringCriterion,
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Every criterion's verdict by the full :func:`analyze` at each point (row-major)."""
    from platoonlab.analysis import analyze

    size = shape[0] * shape[1]
    stable = np.zeros(size, dtype=bool)
    dmargin = np.full(size, np.nan)
    sufficient = np.zeros(size, dtype=bool)
    margins = {c.value: np.full(size, np.nan) for c in (*CRITERIA, StringCriterion.ALL)}
    for k, update in enumerate(points):
        rep = analyze(config.replace(update), criterion)
        stable[k] = rep.internally_stable
        for c, v in verdicts(rep).items():
            m = v.margin
            margins[c.value][k] = np.nan if m is None or (math.isinf(m) and m < 0) else m
        dm = rep.to_dict().get("delay_margin")
        dmargin[k] = np.inf if dm is None else float(dm)
        sufficient[k] = bool(rep.sufficient_conditions_hold)
        if progress is not None:
            progress("analyzing each point", k + 1, size)
    out = {name: m.reshape(shape) for name, m in margins.items()}
    return {
        "internally_stable": stable.reshape(shape),
        "string_margin": out[criterion.value],
        "margins": out,
        "delay_margin": dmargin.reshape(shape),
        "sufficient": sufficient.reshape(shape),
        "r": r_values(config, every_vehicle=True),
    }
