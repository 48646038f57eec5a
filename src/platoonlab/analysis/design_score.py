"""Exact (or screened) scores of candidate points over a scenario set, for the search.

A candidate's *slack* is the worst over the scenarios of

    min(criterion margin - min_margin,  (Δ* - min_delay_margin) / min_delay_margin)

(the second term only with ``--min-delay-margin``); it is feasible when slack >= 0. The
verdicts are the closed-form ones of :mod:`platoonlab.analysis.mpf_batch` for the largest
platoon size, which covers every smaller one; per-vehicle gains are judged by
:mod:`platoonlab.analysis.design_vehicles`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from platoonlab.analysis.design_points import Evaluation, Point, Scenario
from platoonlab.analysis.design_problem import DesignProblem
from platoonlab.analysis.design_spacing import SpacingLimit
from platoonlab.analysis.mpf_batch import Batch, BatchVerdicts, FloatArray, evaluate
from platoonlab.analysis.params import loop_params
from platoonlab.config import Config

ROBUST_POINTS = 9  # fine scenario grid per range
START_POINTS = 3  # scenario grid per range of the first round
FEASIBLE_TOL = 1e-10  # relative: a norm within it of its bound holds (analyze: 1e-9) [-]


@dataclass(frozen=True)
class Scores:
    """Worst over scenarios for G points (arrays (G,)), and the raw verdicts (G, M)."""

    slack: FloatArray
    objective: FloatArray
    raw: BatchVerdicts
    per_scenario: FloatArray  # (G, M) slack
    spacing: FloatArray  # (G,) simulated max |e_i(t)| [m]; NaN where not simulated


def score(
    problem: DesignProblem,
    gains: FloatArray,  # (G, 3)
    h: FloatArray,  # (G,)
    scen: tuple[FloatArray, FloatArray],
    exact: bool,
) -> Scores:
    tau, delay = scen
    cfg = problem.config
    batch = Batch.of(
        tau=tau[None, :],
        kp=gains[:, 0:1],
        kv=gains[:, 1:2],
        ka=gains[:, 2:3],
        h=h[:, None],
        delay=delay[None, :],
        n=problem.vehicles,
        r=design_r(cfg),
        delay_own_state=cfg.controller.delay_own_state,
    )
    v = evaluate(batch, exact=exact)
    crit = v.margins()[problem.criterion.value]
    slack = crit - problem.min_margin + FEASIBLE_TOL
    if problem.min_delay_margin > 0:
        dm = (v.delay_margin - problem.min_delay_margin) / problem.min_delay_margin
        slack = np.minimum(slack, np.where(v.internally_stable, dm, -np.inf))
    spacing = np.full(gains.shape[0], np.nan)
    if exact and problem.spacing is not None:
        spacing = _spacing(problem, problem.spacing, gains, h, scen, slack)
    with np.errstate(divide="ignore"):
        m_delay = np.where(np.isinf(v.delay_margin), 1.0, 1.0 - delay.max() / v.delay_margin)
    w = problem.weights
    worst_crit = crit.min(axis=1)
    objective = (
        w.string * worst_crit
        + w.delay * m_delay.min(axis=1)
        - w.peak * (v.leader_to_last.max(axis=1) - 1.0)
    )
    objective = np.where(np.isfinite(objective), objective, -np.inf)
    return Scores(
        slack=slack.min(axis=1), objective=objective, raw=v, per_scenario=slack, spacing=spacing
    )


def nominal_column(problem: DesignProblem, scen: tuple[FloatArray, FloatArray]) -> int | None:
    """The scenario of the config's own τ and Δ (where its leader profile is simulated)."""
    p = loop_params(problem.config, problem.config.n - 1)
    hit = np.flatnonzero((scen[0] == p.tau) & (scen[1] == p.delay))
    return int(hit[0]) if hit.size else None


def _spacing(
    problem: DesignProblem,
    limit: SpacingLimit,
    gains: FloatArray,
    h: FloatArray,
    scen: tuple[FloatArray, FloatArray],
    slack: FloatArray,  # (G, M), updated in place
) -> FloatArray:
    """Simulate the internally stable points (one batch) and fold the spacing term
    ``(M - e)/M`` into their slack at the nominal scenario; returns e [m] (NaN where not
    simulated). Infeasible points get the term too, so that the search ranks them by their
    true distance to the feasible set, not only by the exact verdicts'."""
    out = np.full(gains.shape[0], np.nan)
    ok = np.flatnonzero(np.isfinite(slack.min(axis=1)))
    if ok.size == 0:
        return out
    points = [Point.of(gains[k], float(h[k])) for k in ok]
    out[ok] = limit.errors(points)
    term = limit.slack(points)
    col = nominal_column(problem, scen)
    cols = slice(None) if col is None else slice(col, col + 1)
    slack[ok, cols] = np.minimum(slack[ok, cols], term[:, None])
    return out


def design_r(config: Config) -> int:
    """The platoon's r: the largest r_i."""
    return max(len(config.topology.predecessors(i)) for i in range(1, config.n))


def search_value(s: Scores) -> FloatArray:
    """What the search maximises: feasible sets rank above every infeasible one.

    A feasible set scores ``1 + tanh(J)`` in (0, 2) (J the margin objective: among gain
    sets that meet the request, larger delay headroom and a smaller leader-to-last peak
    win); an infeasible one scores its slack (< 0), so the search climbs towards the
    feasible region. The position and paper criteria's margins are never positive
    (|P_i/P_{i-1}(0)| = r_i |H_l(0)| = 1), hence J, not the slack, ranks feasible sets.
    """
    out: FloatArray = np.where(s.slack >= 0, 1.0 + np.tanh(s.objective), s.slack)
    return out


def scenario_grid(problem: DesignProblem, num: int) -> tuple[FloatArray, FloatArray]:
    p = loop_params(problem.config, problem.config.n - 1)
    taus = problem.scenario_axis("tau", p.tau, num)
    delays = problem.scenario_axis("delay", p.delay, num)
    tt, dd = np.meshgrid(taus, delays, indexing="ij")
    return tt.ravel(), dd.ravel()


def evaluate_point(
    problem: DesignProblem, point: Point, scen: tuple[FloatArray, FloatArray] | None = None
) -> Evaluation:
    """``point`` judged exactly over ``scen`` (default: the fine robust grid)."""
    scen = scenario_grid(problem, ROBUST_POINTS) if scen is None else scen
    if point.vehicles:
        return evaluate_chain(problem, point, scen)
    g = np.array([[point.kp, point.kv, point.ka]])
    s = score(problem, g, np.array([point.h]), scen, exact=True)
    m = int(np.argmin(s.per_scenario[0]))
    margins = {k: float(v[0].min()) for k, v in s.raw.margins().items()}
    worst = Scenario(float(scen[0][m]), float(scen[1][m]), problem.vehicles)
    error = float(s.spacing[0])
    binding = ""
    if problem.spacing is not None and not math.isnan(error):
        term = float(problem.spacing.slack([point])[0])
        binding = spacing_binding(problem, error, term, float(s.per_scenario[0, m]))
    return Evaluation(
        point=point,
        slack=float(s.slack[0]),
        margins=margins,
        delay_margin=float(s.raw.delay_margin[0].min()),
        peak=float(s.raw.leader_to_last[0].max()),
        objective=float(s.objective[0]),
        worst=worst,
        binding=binding or binding_of(problem, s.raw, m),
        max_spacing_error=None if math.isnan(error) else error,
    )


def spacing_binding(problem: DesignProblem, error: float, term: float, slack: float) -> str:
    """The binding constraint's name when the simulated spacing term sets ``slack``."""
    if problem.max_spacing_error is None or term > slack:
        return ""
    what = "a collision" if math.isinf(error) else f"largest spacing error {error:.4g} m"
    return (
        f"simulated leader profile: {what} vs --max-spacing-error {problem.max_spacing_error:g} m"
    )


def evaluate_chain(
    problem: DesignProblem, point: Point, scen: tuple[FloatArray, FloatArray]
) -> Evaluation:
    """Per-vehicle gains judged exactly, vehicle by vehicle, over ``scen``."""
    from platoonlab.analysis.design_vehicles import chain

    slack, dmargin, margin = chain(
        problem, list(point.vehicles), point.h, scen, design_r(problem.config)
    )
    vi, mi = np.unravel_index(int(np.argmin(slack)), slack.shape)
    v, m = int(vi), int(mi)
    crit = problem.criterion.value
    worst = float(slack.min())
    binding = f"vehicle {v + 1}: {crit} margin {float(margin[v, m]):+.3g}" + (
        "" if slack[v, m] >= 0 else " (fails)"
    )
    error = math.nan
    if problem.spacing is not None and math.isfinite(worst):  # internally stable: simulate
        error = float(problem.spacing.errors([point])[0])
        term = float(problem.spacing.slack([point])[0])
        sim = spacing_binding(problem, error, term, worst)
        if sim:
            binding, worst = sim, term
            col = nominal_column(problem, scen)
            m = m if col is None else col
    return Evaluation(
        point=point,
        slack=worst,
        margins={crit: float(margin.min())},
        delay_margin=float(dmargin.min()),
        peak=math.nan,
        objective=math.nan,
        worst=Scenario(float(scen[0][m]), float(scen[1][m]), problem.vehicles),
        binding=binding,
        max_spacing_error=None if math.isnan(error) else error,
    )


def binding_of(problem: DesignProblem, v: BatchVerdicts, m: int) -> str:
    """What limits the slack at scenario ``m`` of the first point."""
    if not v.internally_stable[0, m]:
        return "internal stability (a root of the platoon's loop in Re s >= 0)"
    margins = {k: float(x[0, m]) for k, x in v.margins().items()}
    crit = problem.criterion.value
    dm = float(v.delay_margin[0, m])
    if problem.min_delay_margin > 0:
        rel = (dm - problem.min_delay_margin) / problem.min_delay_margin
        if rel < margins[crit] - problem.min_margin:
            return (
                f"delay margin Δ* = {dm:.4g} s vs --min-delay-margin {problem.min_delay_margin:g} s"
            )
    names = ("error", "position", "paper") if crit == "all" else (crit,)
    which = min(names, key=lambda k: margins[k])
    if which == "position":
        i = int(np.argmax(v.position[0, m])) + 1
        return f"position: ||P{i}/P{i - 1}||∞ = {v.position[0, m, i - 1]:.4f}"
    if which == "error":
        i = int(np.argmax(v.spacing[0, m])) + 2
        return f"error: ||E{i}/E{i - 1}||∞ = {v.spacing[0, m, i - 2]:.4f}"
    i = int(np.argmax(v.paper[0, m])) + 1
    r_i = min(i, design_r(problem.config))
    return f"paper: vehicle {i} r_i max_l ||H_l||∞ = {v.paper[0, m, i - 1]:.4f} (r_i = {r_i})"
