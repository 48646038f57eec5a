"""``design(problem) -> DesignResult``: gains (and headway) that are exactly stable, robustly.

The unknowns are the linear law's shared gains (kp, kv, ka) and, for the ``headway``
objective, the headway h; τ, Δ, r and the platoon size come from the config (or from the
robust ranges). Every candidate is judged on a set of *scenarios* (τ, Δ) by the exact
closed-form verdicts of :mod:`platoonlab.analysis.mpf_batch` for the largest platoon size,
which covers every smaller one. A candidate's *slack* is the worst over the scenarios of

    min(criterion margin - min_margin,  (Δ* - min_delay_margin) / min_delay_margin)

(the second term only with ``--min-delay-margin``); it is feasible when slack >= 0
(:mod:`platoonlab.analysis.design_score`).

The modules, one concept each: the candidates and their evaluations
(:mod:`~platoonlab.analysis.design_points`), the gain box
(:mod:`~platoonlab.analysis.design_box`), the scores (:mod:`~platoonlab.analysis.design_score`),
the search (:mod:`~platoonlab.analysis.design_search`), per-follower gains
(:mod:`~platoonlab.analysis.design_vehicles`), the robust check
(:mod:`~platoonlab.analysis.design_robust`), the verification by ``analyze``
(:mod:`~platoonlab.analysis.design_verify`) and the figure's region
(:mod:`~platoonlab.analysis.design_region`); this module holds the request's checks, the
exchange loop and the result.

Method, at one headway (``design_search.best_at``):

1. coarse-to-fine global search: a grid over the gain box (log in kp) screened with the
   coarse frequency grid — each screened margin is an upper bound, so a rejected set is truly
   rejected — then a finer grid around the best cells;
2. the best few, evaluated exactly (dense grid, golden refinement, ω -> ∞ limit);
3. local refinement: Nelder-Mead (scipy) on the exact slack (or the ``margin`` objective)
   in the box normalised to [0, 1]^3.

``headway``: a log scan of h from the lower bound finds the first feasible headway, then
bisection to ``h_tol`` between it and the last infeasible one (feasibility grows with h for
these loops as the scan shows; bisection returns a feasible h whatever the shape), and the
gains at that h are re-centred by step 3 for the largest slack. ``margin``: at the config's
h, maximise :class:`~platoonlab.analysis.design_problem.Weights`' J over feasible gains.

Gains (``DesignProblem.gains``): ``shared`` searches one (kp, kv, ka) as above;
``per-vehicle`` designs one set per follower front to back
(:mod:`platoonlab.analysis.design_vehicles`) inside the same headway scan and bisection;
``auto`` tries shared gains first and per-vehicle ones when no shared design exists (on the
paper's TPF platoon no shared gain set meets ``position``: vehicle 2's ||P_2/P_1||∞ > 1).

Robustness (``design_robust.robust_check``): the design is checked exactly on a fine scenario grid
(9 points per range) refined around its worst point; a violating scenario is added to the
set and the search repeats (an exchange method; at most ``ROBUST_ROUNDS`` rounds). Finally
every returned design is verified by the full :func:`platoonlab.analysis.analyze` of the
whole platoon (every vehicle, the general interconnection) at the nominal and worst
scenarios and both platoon sizes, and the design is reported feasible only if that agrees.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np

from platoonlab.analysis.design_points import Evaluation, Point, Scenario, designed_config
from platoonlab.analysis.design_problem import DesignProblem, GainMode, Objective
from platoonlab.analysis.design_region import RegionSlice, region_slice
from platoonlab.analysis.design_robust import robust_check
from platoonlab.analysis.design_score import START_POINTS, evaluate_point, scenario_grid
from platoonlab.analysis.design_search import Progress, best_at, shortest_headway
from platoonlab.analysis.design_verify import (
    Verification,
    original_gains,
    verification_scenarios,
    verify,
)
from platoonlab.analysis.maps import homogeneous_mpf
from platoonlab.analysis.params import loop_params, require_linear
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "DesignResult",
    "Evaluation",
    "Point",
    "Progress",
    "RegionSlice",
    "Scenario",
    "Verification",
    "design",
    "designed_config",
    "evaluate_point",
    "region_slice",
    "verify",
]

ROBUST_ROUNDS = 3  # exchange rounds of the robust check


@dataclass(frozen=True)
class DesignResult:
    """The answer: the design (or the closest infeasible point), its checks, the original."""

    problem: DesignProblem
    feasible: bool
    design: Evaluation  # over the fine robust grid; the closest point when infeasible
    original: Evaluation  # the config's own gains and headway, same scenarios
    verifications: tuple[Verification, ...]
    headways: tuple[tuple[float, bool], ...]  # (h, feasible) in the order tried
    reason: str  # why infeasible, or "" when feasible
    notes: tuple[str, ...] = ()

    @property
    def config(self) -> Config:
        """The designed config (only meaningful when :attr:`feasible`)."""
        return designed_config(self.problem.config, self.design.point)

    def plot(self) -> Figure:
        """The feasible kp-kv region at the design's ka and h with both points marked
        (computes :func:`region_slice`, exact verdicts on a 41 × 41 grid); nothing is
        written: ``platoonlab.plot.save(result.plot(), path)`` does. Shared gains only."""
        if self.design.point.vehicles:
            raise AnalysisError("design: the feasible-region figure is for shared gains")
        return region_slice(self).plot()


def _check(problem: DesignProblem) -> None:
    require_linear(problem.config)
    if not homogeneous_mpf(problem.config):
        raise AnalysisError(
            "design: needs a homogeneous MPF platoon of the linear law (identical followers,"
            " topology mpf/pf); other platoons can be checked with analyze"
        )
    keys = {"tau", "headway", "kp", "kv", "ka"}
    for ov in problem.config.raw.vehicles:
        dumped = ov.model_dump(exclude_none=True)
        if keys & set(dumped):
            raise AnalysisError(
                f"vehicles[index={ov.index}]: design sets tau, headway and gains for every"
                " vehicle; remove the per-vehicle override"
            )
    if problem.per_vehicle and problem.objective is not Objective.HEADWAY:
        raise AnalysisError("--gains per-vehicle: only with --objective headway")
    lo, hi = problem.bounds["h"]
    if problem.objective is Objective.HEADWAY and not 0 < lo <= hi:
        raise AnalysisError(f"--bound h: need 0 < LO <= HI, got {lo:g}:{hi:g}")


def design(problem: DesignProblem, progress: Progress | None = None) -> DesignResult:
    """Solve ``problem`` (see the module docstring for the method).

    ``gains = auto``: shared gains first; when no shared design exists (and per-vehicle gains
    apply: the headway objective, no robust platoon size), one gain set per follower.
    """
    if problem.gains is not GainMode.AUTO:
        return _design(problem, progress)
    shared = _design(replace(problem, gains=GainMode.SHARED), progress)
    if shared.feasible or problem.objective is not Objective.HEADWAY:
        return shared
    if problem.vehicles < 3:
        return shared
    if progress is not None:
        progress("no shared design: one gain set per follower")
    per = _design(replace(problem, gains=GainMode.PER_VEHICLE), progress)
    note = f"shared gains: infeasible ({shared.reason}); designed one gain set per follower"
    return replace(per, notes=(*per.notes, note))


def _design(problem: DesignProblem, progress: Progress | None) -> DesignResult:
    _check(problem)
    say = progress or (lambda _msg: None)
    scen = scenario_grid(problem, START_POINTS)
    base_h = loop_params(problem.config, problem.config.n - 1).h
    tried: list[tuple[float, bool]] = []
    for _round in range(ROBUST_ROUNDS):
        tried.clear()
        if problem.objective is Objective.HEADWAY:
            g, h, ok = shortest_headway(problem, scen, tried, say)
        else:
            g, val, _ = best_at(problem, base_h, scen, refine=True)
            h, ok = base_h, val >= 0
            say(f"margin objective at h = {h:g} s: {'feasible' if ok else 'infeasible'}")
        point = Point.of(g, h, problem.vehicles - 1 if problem.per_vehicle else 0)
        ev, worst = robust_check(problem, point)
        say(f"robust check: worst slack {ev.slack:+.4f} at τ = {worst.tau:g}, Δ = {worst.delay:g}")
        if not ok or ev.feasible:
            break
        scen = (np.append(scen[0], worst.tau), np.append(scen[1], worst.delay))
    kp0, kv0, ka0 = original_gains(problem.config)
    original = evaluate_point(problem, Point(kp0, kv0, ka0, base_h))
    if not ok or not ev.feasible:
        reason = (
            "no gain set in the bounds meets the request"
            + (f" at any h in [{problem.bounds['h'][0]:g}, {problem.bounds['h'][1]:g}] s"
               if problem.objective is Objective.HEADWAY else f" at h = {base_h:g} s")
            + f"; the closest point (h = {point.h:.4g} s) binds on {ev.binding}"
        )  # fmt: skip
        return DesignResult(problem, False, ev, original, (), tuple(tried), reason)
    checks = verification_scenarios(problem, ev.worst)
    vers = []
    for k, sc in enumerate(checks):
        say(f"verifying with analyze ({k + 1}/{len(checks)})")
        vers.append(verify(problem, point, sc))
    failed = [v for v in vers if not v.holds]
    reason = (
        ""
        if not failed
        else f"the full analyze disagrees at {failed[0].scenario.to_dict()}: the closed-form"
        " search and the interconnection differ; not written"
    )
    return DesignResult(problem, not failed, ev, original, tuple(vers), tuple(tried), reason)
