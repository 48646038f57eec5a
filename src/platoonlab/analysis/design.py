"""``design(problem) -> DesignResult``: gains (and headway) that are exactly stable, robustly.

The unknowns are the linear law's shared gains (kp, kv, ka) and, for the ``headway``
objective, the headway h; τ, Δ, r and the platoon size come from the config (or from the
robust ranges). Every candidate is judged on a set of *scenarios* (τ, Δ) by the exact
closed-form verdicts of :mod:`platoonlab.analysis.mpf_batch` for the largest platoon size,
which covers every smaller one. A candidate's *slack* is the worst over the scenarios of

    min(criterion margin - min_margin,  (Δ* - min_delay_margin) / min_delay_margin)

(the second term only with ``--min-delay-margin``); it is feasible when slack >= 0.

Method, at one headway (``_best_at``):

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

Robustness (``_robust_check``): the design is checked exactly on a fine scenario grid
(9 points per range) refined around its worst point; a violating scenario is added to the
set and the search repeats (an exchange method; at most ``ROBUST_ROUNDS`` rounds). Finally
every returned design is verified by the full :func:`platoonlab.analysis.analyze` of the
whole platoon (every vehicle, the general interconnection) at the nominal and worst
scenarios and both platoon sizes, and the design is reported feasible only if that agrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from platoonlab.analysis.assess import analyze
from platoonlab.analysis.criteria import CriterionVerdict, StringCriterion, verdicts
from platoonlab.analysis.design_problem import GAINS, DesignProblem, GainMode, Objective
from platoonlab.analysis.maps import homogeneous_mpf
from platoonlab.analysis.mpf_batch import Batch, BatchVerdicts, FloatArray, evaluate
from platoonlab.analysis.params import loop_params, require_linear
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

Progress = Callable[[str], None]
"""Called with a short description after each step of the search."""

SCAN_POINTS = 8  # log-spaced headways of the first scan
TOP_EXACT = 16  # screened candidates evaluated exactly
ROBUST_ROUNDS = 3  # exchange rounds of the robust check
ROBUST_POINTS = 9  # fine scenario grid per range
START_POINTS = 3  # scenario grid per range of the first round
FEASIBLE_TOL = 1e-10  # relative: a norm within it of its bound holds (analyze: 1e-9) [-]


# ---------------------------------------------------------------- points and scores
@dataclass(frozen=True)
class Point:
    """One candidate: gains (1/s², 1/s, –) and headway [s]."""

    kp: float
    kv: float
    ka: float
    h: float
    vehicles: tuple[tuple[float, float, float], ...] = ()  # per follower 1..N-1, if designed

    def updates(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "controller.kp": self.kp,
            "controller.kv": self.kv,
            "controller.ka": self.ka,
            "spacing.headway": self.h,
        }
        if self.vehicles:
            out["vehicles"] = [
                {"index": i, "kp": g[0], "kv": g[1], "ka": g[2]}
                for i, g in enumerate(self.vehicles, start=1)
            ]
        return out

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {"kp": self.kp, "kv": self.kv, "ka": self.ka, "h": self.h}
        if self.vehicles:
            out["per_vehicle"] = [
                {"index": i, "kp": g[0], "kv": g[1], "ka": g[2]}
                for i, g in enumerate(self.vehicles, start=1)
            ]
        return out

    @staticmethod
    def of(g: FloatArray, h: float, vehicles: int = 0) -> Point:
        """From gains (3,) or per-vehicle gains (V, 3), padded with the last row to ``vehicles``."""
        if g.ndim == 1:
            return Point(float(g[0]), float(g[1]), float(g[2]), h)
        rows = [tuple(float(x) for x in row) for row in g]
        rows += [rows[-1]] * max(0, vehicles - len(rows))
        per = tuple((r[0], r[1], r[2]) for r in rows)
        return Point(per[0][0], per[0][1], per[0][2], h, per)


@dataclass(frozen=True)
class Scenario:
    """An uncertain parameter set: lag τ [s], delay Δ [s], vehicles N."""

    tau: float
    delay: float
    vehicles: int

    def to_dict(self) -> dict[str, float | int]:
        return {"tau": self.tau, "delay": self.delay, "vehicles": self.vehicles}


@dataclass(frozen=True)
class Evaluation:
    """A point judged exactly over a scenario set: worst cases and the binding constraint."""

    point: Point
    slack: float
    margins: dict[str, float]  # criterion name -> worst relative margin
    delay_margin: float  # worst exact Δ* [s]
    peak: float  # worst ||P_{N-1}/P_0||∞
    objective: float  # J of the margin objective
    worst: Scenario  # where the slack is smallest
    binding: str  # what limits the slack there

    @property
    def feasible(self) -> bool:
        return self.slack >= 0

    def to_dict(self) -> dict[str, Any]:
        return {
            **self.point.to_dict(),
            "slack": _finite(self.slack),
            "feasible": self.feasible,
            "margins": {k: _finite(v) for k, v in self.margins.items()},
            "delay_margin": _finite(self.delay_margin),
            "peak_leader_to_last": _finite(self.peak),
            "objective": _finite(self.objective),
            "worst_case": self.worst.to_dict(),
            "binding": self.binding,
        }


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class _Scores:
    """Worst over scenarios for G points (arrays (G,)), and the raw verdicts (G, M)."""

    slack: FloatArray
    objective: FloatArray
    raw: BatchVerdicts
    per_scenario: FloatArray  # (G, M) slack


def _score(
    problem: DesignProblem,
    gains: FloatArray,  # (G, 3)
    h: FloatArray,  # (G,)
    scen: tuple[FloatArray, FloatArray],
    exact: bool,
) -> _Scores:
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
        r=_design_r(cfg),
        delay_own_state=cfg.controller.delay_own_state,
    )
    v = evaluate(batch, exact=exact)
    crit = v.margins()[problem.criterion.value]
    slack = crit - problem.min_margin + FEASIBLE_TOL
    if problem.min_delay_margin > 0:
        dm = (v.delay_margin - problem.min_delay_margin) / problem.min_delay_margin
        slack = np.minimum(slack, np.where(v.internally_stable, dm, -np.inf))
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
    return _Scores(slack=slack.min(axis=1), objective=objective, raw=v, per_scenario=slack)


def _design_r(config: Config) -> int:
    """The platoon's r: the largest r_i."""
    return max(len(config.topology.predecessors(i)) for i in range(1, config.n))


def _value(s: _Scores) -> FloatArray:
    """What the search maximises: feasible sets rank above every infeasible one.

    A feasible set scores ``1 + tanh(J)`` in (0, 2) (J the margin objective: among gain
    sets that meet the request, larger delay headroom and a smaller leader-to-last peak
    win); an infeasible one scores its slack (< 0), so the search climbs towards the
    feasible region. The position and paper criteria's margins are never positive
    (|P_i/P_{i-1}(0)| = r_i |H_l(0)| = 1), hence J, not the slack, ranks feasible sets.
    """
    out: FloatArray = np.where(s.slack >= 0, 1.0 + np.tanh(s.objective), s.slack)
    return out


# ---------------------------------------------------------------- the gain box
def _axes(problem: DesignProblem) -> list[FloatArray]:
    out = []
    for name in GAINS:
        lo, hi = problem.bounds[name]
        n = problem.resolution
        if hi <= lo:
            out.append(np.array([lo]))
        elif name == "kp":
            out.append(np.geomspace(lo, hi, n))
        else:
            out.append(np.linspace(lo, hi, n))
    return out


def _to_unit(problem: DesignProblem, g: FloatArray) -> FloatArray:
    u = np.empty_like(g)
    for k, name in enumerate(GAINS):
        lo, hi = problem.bounds[name]
        if hi <= lo:
            u[..., k] = 0.0
        elif name == "kp":
            u[..., k] = np.log(g[..., k] / lo) / np.log(hi / lo)
        else:
            u[..., k] = (g[..., k] - lo) / (hi - lo)
    return u


def _from_unit(problem: DesignProblem, u: FloatArray) -> FloatArray:
    g = np.empty_like(u)
    u = np.clip(u, 0.0, 1.0)
    for k, name in enumerate(GAINS):
        lo, hi = problem.bounds[name]
        if hi <= lo:
            g[..., k] = lo
        elif name == "kp":
            g[..., k] = lo * (hi / lo) ** u[..., k]
        else:
            g[..., k] = lo + u[..., k] * (hi - lo)
    return g


def _free(problem: DesignProblem) -> list[int]:
    return [k for k, n in enumerate(GAINS) if problem.bounds[n][1] > problem.bounds[n][0]]


def _best_at(
    problem: DesignProblem,
    h: float,
    scen: tuple[FloatArray, FloatArray],
    refine: bool,
) -> tuple[FloatArray, float, float]:
    """The best gains (3,) at headway ``h``, their exact value and the best screened one."""
    axes = _axes(problem)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    hh = np.full(grid.shape[0], h)
    coarse = _value(_score(problem, grid, hh, scen, exact=False))
    # Finer grids around the best coarse cells (one coarse step either side).
    step = 1.0 / max(problem.resolution - 1, 1)
    free = _free(problem)
    local = []
    for k in np.argsort(-coarse)[:3]:
        u0 = _to_unit(problem, grid[k])
        offs = np.linspace(-step, step, 5)
        mesh = np.stack(np.meshgrid(*([offs] * len(free)), indexing="ij"), -1).reshape(
            -1, len(free)
        )
        u = np.repeat(u0[None, :], mesh.shape[0], axis=0)
        u[:, free] += mesh
        local.append(_from_unit(problem, u))
    fine = np.concatenate(local)
    fine_v = _value(_score(problem, fine, np.full(fine.shape[0], h), scen, exact=False))
    cand = np.concatenate([grid, fine])
    vals = np.concatenate([coarse, fine_v])
    top = cand[np.argsort(-vals, kind="stable")[:TOP_EXACT]]
    exact = _value(_score(problem, top, np.full(top.shape[0], h), scen, exact=True))
    best = int(np.argmax(exact))
    g, val = top[best], float(exact[best])
    if refine and free and np.isfinite(val):
        g, val = _nelder_mead(problem, g, val, h, scen)
    return g, val, float(vals.max())


def _nelder_mead(
    problem: DesignProblem,
    g0: FloatArray,
    v0: float,
    h: float,
    scen: tuple[FloatArray, FloatArray],
) -> tuple[FloatArray, float]:
    free = _free(problem)
    u0 = _to_unit(problem, g0)

    def gains(x: FloatArray) -> FloatArray:
        u = u0.copy()
        u[free] = x
        return _from_unit(problem, u)

    def cost(x: FloatArray) -> float:
        g = gains(np.asarray(x))[None, :]
        v = float(_value(_score(problem, g, np.array([h]), scen, exact=True))[0])
        return -v if math.isfinite(v) else 1e6

    x0 = u0[free]
    simplex = np.vstack([x0] + [x0 + 0.04 * np.eye(len(free))[k] for k in range(len(free))])
    res = minimize(
        cost,
        x0,
        method="Nelder-Mead",
        bounds=[(0.0, 1.0)] * len(free),
        options={
            "maxfev": problem.refine_iterations,
            "initial_simplex": np.clip(simplex, 0, 1),
            "xatol": 1e-5,
            "fatol": 1e-7,
        },
    )
    if -float(res.fun) > v0:
        return gains(np.asarray(res.x)), -float(res.fun)
    return g0, v0


# ---------------------------------------------------------------- evaluation
def _scenarios(problem: DesignProblem, num: int) -> tuple[FloatArray, FloatArray]:
    p = loop_params(problem.config, problem.config.n - 1)
    taus = problem.scenario_axis("tau", p.tau, num)
    delays = problem.scenario_axis("delay", p.delay, num)
    tt, dd = np.meshgrid(taus, delays, indexing="ij")
    return tt.ravel(), dd.ravel()


def evaluate_point(
    problem: DesignProblem, point: Point, scen: tuple[FloatArray, FloatArray] | None = None
) -> Evaluation:
    """``point`` judged exactly over ``scen`` (default: the fine robust grid)."""
    scen = _scenarios(problem, ROBUST_POINTS) if scen is None else scen
    if point.vehicles:
        return _evaluate_chain(problem, point, scen)
    g = np.array([[point.kp, point.kv, point.ka]])
    s = _score(problem, g, np.array([point.h]), scen, exact=True)
    m = int(np.argmin(s.per_scenario[0]))
    margins = {k: float(v[0].min()) for k, v in s.raw.margins().items()}
    worst = Scenario(float(scen[0][m]), float(scen[1][m]), problem.vehicles)
    return Evaluation(
        point=point,
        slack=float(s.slack[0]),
        margins=margins,
        delay_margin=float(s.raw.delay_margin[0].min()),
        peak=float(s.raw.leader_to_last[0].max()),
        objective=float(s.objective[0]),
        worst=worst,
        binding=_binding(problem, s.raw, m),
    )


def _evaluate_chain(
    problem: DesignProblem, point: Point, scen: tuple[FloatArray, FloatArray]
) -> Evaluation:
    """Per-vehicle gains judged exactly, vehicle by vehicle, over ``scen``."""
    from platoonlab.analysis.design_vehicles import chain

    slack, dmargin, margin = chain(
        problem, list(point.vehicles), point.h, scen, _design_r(problem.config)
    )
    v, m = np.unravel_index(int(np.argmin(slack)), slack.shape)
    crit = problem.criterion.value
    return Evaluation(
        point=point,
        slack=float(slack.min()),
        margins={crit: float(margin.min())},
        delay_margin=float(dmargin.min()),
        peak=math.nan,
        objective=math.nan,
        worst=Scenario(float(scen[0][m]), float(scen[1][m]), problem.config.n),
        binding=f"vehicle {int(v) + 1}: {crit} margin {float(margin[v, m]):+.3g}"
        + ("" if slack[v, m] >= 0 else " (fails)"),
    )


def _binding(problem: DesignProblem, v: BatchVerdicts, m: int) -> str:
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
    r_i = min(i, _design_r(problem.config))
    return f"paper: vehicle {i} r_i max_l ||H_l||∞ = {v.paper[0, m, i - 1]:.4f} (r_i = {r_i})"


# ---------------------------------------------------------------- robustness
def _robust_check(problem: DesignProblem, point: Point) -> tuple[Evaluation, Scenario]:
    """The exact worst case of ``point`` on the fine scenario grid, refined around it."""
    fine = _scenarios(problem, ROBUST_POINTS)
    ev = evaluate_point(problem, point, fine)
    taus, delays = np.unique(fine[0]), np.unique(fine[1])
    w = ev.worst

    def around(vals: FloatArray, x: float) -> FloatArray:
        k = int(np.searchsorted(vals, x))
        lo, hi = vals[max(k - 1, 0)], vals[min(k + 1, vals.size - 1)]
        return np.linspace(lo, hi, 5) if hi > lo else np.array([x])

    tt, dd = np.meshgrid(around(taus, w.tau), around(delays, w.delay), indexing="ij")
    zoom = evaluate_point(problem, point, (tt.ravel(), dd.ravel()))
    worst = zoom if zoom.slack < ev.slack else ev
    return replace(ev, slack=min(ev.slack, zoom.slack), worst=worst.worst,
                   binding=worst.binding), worst.worst  # fmt: skip


# ---------------------------------------------------------------- verification
@dataclass(frozen=True)
class Verification:
    """The full ``analyze`` of the designed config at one scenario."""

    scenario: Scenario
    internally_stable: bool
    delay_margin: float  # [s]
    verdicts: dict[StringCriterion, CriterionVerdict]
    holds: bool  # the requested criterion, stability and the delay-margin floor

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario.to_dict(),
            "internally_stable": self.internally_stable,
            "delay_margin": _finite(self.delay_margin),
            "criteria": {c.value: v.to_dict() for c, v in self.verdicts.items()},
            "holds": self.holds,
        }


def designed_config(config: Config, point: Point) -> Config:
    """``config`` with the designed gains and headway."""
    return config.replace(point.updates())


def verify(problem: DesignProblem, point: Point, scenario: Scenario) -> Verification:
    """Run the full :func:`analyze` (general interconnection, every vehicle) at ``scenario``."""
    cfg = designed_config(problem.config, point).replace(
        {"vehicle.tau": scenario.tau, "comms.delay": scenario.delay,
         "platoon.vehicles": scenario.vehicles}
    )  # fmt: skip
    rep = analyze(cfg, problem.criterion)
    vs = verdicts(rep)
    ok = bool(vs[problem.criterion].holds) and rep.internally_stable
    ok = ok and rep.delay_margin >= problem.min_delay_margin
    return Verification(scenario, rep.internally_stable, rep.delay_margin, vs, ok)


# ---------------------------------------------------------------- the result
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


def _round_up(x: float, step: float) -> float:
    return math.ceil(x / step - 1e-9) * step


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
    if problem.per_vehicle and problem.range_of("vehicles") is not None:
        raise AnalysisError("--gains per-vehicle: gains are designed for the config's vehicles;"
                            " drop --robust platoon.vehicles")  # fmt: skip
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
    if problem.range_of("vehicles") is not None or problem.config.n < 3:
        return shared
    if progress is not None:
        progress("no shared design: one gain set per follower")
    per = _design(replace(problem, gains=GainMode.PER_VEHICLE), progress)
    note = f"shared gains: infeasible ({shared.reason}); designed one gain set per follower"
    return replace(per, notes=(*per.notes, note))


def _design(problem: DesignProblem, progress: Progress | None) -> DesignResult:
    _check(problem)
    say = progress or (lambda _msg: None)
    scen = _scenarios(problem, START_POINTS)
    base_h = loop_params(problem.config, problem.config.n - 1).h
    tried: list[tuple[float, bool]] = []
    for _round in range(ROBUST_ROUNDS):
        tried.clear()
        if problem.objective is Objective.HEADWAY:
            g, h, ok = _shortest_headway(problem, scen, tried, say)
        else:
            g, val, _ = _best_at(problem, base_h, scen, refine=True)
            h, ok = base_h, val >= 0
            say(f"margin objective at h = {h:g} s: {'feasible' if ok else 'infeasible'}")
        point = Point.of(g, h, problem.config.n - 1 if problem.per_vehicle else 0)
        ev, worst = _robust_check(problem, point)
        say(f"robust check: worst slack {ev.slack:+.4f} at τ = {worst.tau:g}, Δ = {worst.delay:g}")
        if not ok or ev.feasible:
            break
        scen = (np.append(scen[0], worst.tau), np.append(scen[1], worst.delay))
    kp0, kv0, ka0 = _original_gains(problem.config)
    original = evaluate_point(problem, Point(kp0, kv0, ka0, base_h))
    if not ok or not ev.feasible:
        reason = (
            "no gain set in the bounds meets the request"
            + (f" at any h in [{problem.bounds['h'][0]:g}, {problem.bounds['h'][1]:g}] s"
               if problem.objective is Objective.HEADWAY else f" at h = {base_h:g} s")
            + f"; the closest point (h = {point.h:.4g} s) binds on {ev.binding}"
        )  # fmt: skip
        return DesignResult(problem, False, ev, original, (), tuple(tried), reason)
    checks = _verification_scenarios(problem, ev.worst)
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


def _original_gains(config: Config) -> tuple[float, float, float]:
    p = loop_params(config, config.n - 1)
    return p.kp, p.kv, p.ka


def _verification_scenarios(problem: DesignProblem, worst: Scenario) -> list[Scenario]:
    p = loop_params(problem.config, problem.config.n - 1)
    sizes = sorted({problem.config.n, problem.vehicles})
    out = [Scenario(p.tau, p.delay, n) for n in sizes]
    if (worst.tau, worst.delay) != (p.tau, p.delay):
        out.append(Scenario(worst.tau, worst.delay, problem.vehicles))
    return out


Probe = Callable[[float], tuple[FloatArray, float]]
"""h -> (gains, value): value >= 0 when feasible."""


def _homogeneous_probe(
    problem: DesignProblem, scen: tuple[FloatArray, FloatArray]
) -> tuple[Probe, Callable[[FloatArray, float], tuple[FloatArray, float]]]:
    def probe(h: float) -> tuple[FloatArray, float]:
        g, val, screened = _best_at(problem, h, scen, refine=False)
        if val < 0 <= screened and math.isfinite(val):  # the screen saw hope: refine
            g, val = _nelder_mead(problem, g, val, h, scen)
        return g, val

    def finish(g: FloatArray, h: float) -> tuple[FloatArray, float]:
        return _nelder_mead(problem, g, -math.inf, h, scen)

    return probe, finish


def _per_vehicle_probe(
    problem: DesignProblem, scen: tuple[FloatArray, FloatArray]
) -> tuple[Probe, Callable[[FloatArray, float], tuple[FloatArray, float]]]:
    from platoonlab.analysis.design_vehicles import sequential

    n, r = problem.config.n, _design_r(problem.config)

    def probe(h: float) -> tuple[FloatArray, float]:
        gains, slack, _ = sequential(problem, h, scen, n, r)
        return np.array(gains), slack

    return probe, lambda _g, h: probe(h)


def _shortest_headway(
    problem: DesignProblem,
    scen: tuple[FloatArray, FloatArray],
    tried: list[tuple[float, bool]],
    say: Progress,
) -> tuple[FloatArray, float, bool]:
    """Scan then bisect h; returns the re-centred gains at the shortest feasible h."""
    lo, hi = problem.bounds["h"]
    closest: list[tuple[float, FloatArray, float]] = []  # (score, gains, h)
    probe, finish = (_per_vehicle_probe if problem.per_vehicle else _homogeneous_probe)(
        problem, scen
    )

    def feasible(h: float) -> tuple[FloatArray, float]:
        g, val = probe(h)
        tried.append((h, val >= 0))
        closest.append((val, g, h))
        say(f"h = {h:.4f} s: {'feasible' if val >= 0 else 'infeasible'} (score {val:+.4f})")
        return g, val

    hs = np.geomspace(lo, hi, SCAN_POINTS) if hi > lo else np.array([lo])
    prev = None
    for h in hs:
        g, val = feasible(float(h))
        if val >= 0:
            break
        prev = float(h)
    else:
        _, g_best, h_best = max(closest, key=lambda c: c[0])
        return g_best, h_best, False
    h_ok, g_ok = float(h), g
    if prev is not None:
        a = prev
        while h_ok - a > problem.h_tol:
            mid = 0.5 * (a + h_ok)
            g, val = feasible(mid)
            if val >= 0:
                h_ok, g_ok = mid, g
            else:
                a = mid
    h_final = _round_up(h_ok, 1e-3)
    g_fin, val = finish(g_ok, h_final)
    if val < 0:  # not re-confirmed at the rounded headway: keep the bisection's own point
        g_fin, h_final = g_ok, h_ok
    say(f"shortest headway {h_final:.4g} s")
    return g_fin, h_final, True


# ---------------------------------------------------------------- the figure's data
@dataclass(frozen=True)
class RegionSlice:
    """The feasible region in the kp-kv plane at the design's ka and h (exact verdicts)."""

    kp: FloatArray  # (nx,) [1/s²]
    kv: FloatArray  # (ny,) [1/s]
    ka: float
    h: float
    feasible: npt.NDArray[np.bool_]  # (ny, nx)
    stable: npt.NDArray[np.bool_]  # (ny, nx): internally stable in every scenario
    design: Point
    original: Point
    criterion: StringCriterion

    def plot(self) -> Figure:
        """The region on a new figure (:mod:`platoonlab.plot.design`); nothing is written."""
        from platoonlab.plot.design import plot_region

        return plot_region(self)


def region_slice(res: DesignResult, num: int = 41) -> RegionSlice:
    """Screen the kp-kv grid, then decide every point the screen lets through exactly."""
    problem = res.problem
    pt = res.design.point
    kp_lo, kp_hi = problem.bounds["kp"]
    kv_lo, kv_hi = problem.bounds["kv"]
    kps = np.geomspace(kp_lo, kp_hi, num) if kp_hi > kp_lo else np.array([kp_lo])
    kvs = np.linspace(kv_lo, kv_hi, num) if kv_hi > kv_lo else np.array([kv_lo])
    vv, pp = np.meshgrid(kvs, kps, indexing="ij")
    g = np.stack([pp.ravel(), vv.ravel(), np.full(pp.size, pt.ka)], axis=-1)
    scen = _scenarios(problem, START_POINTS)
    hh = np.full(g.shape[0], pt.h)
    coarse = _score(problem, g, hh, scen, exact=False)
    ok = coarse.slack >= 0
    if ok.any():
        exact = _score(problem, g[ok], hh[ok], scen, exact=True)
        ok[ok] = exact.slack >= 0
    stable = coarse.raw.internally_stable.all(axis=1)
    shape = (kvs.size, kps.size)
    return RegionSlice(
        kp=kps,
        kv=kvs,
        ka=pt.ka,
        h=pt.h,
        feasible=ok.reshape(shape),
        stable=stable.reshape(shape),
        design=pt,
        original=res.original.point,
        criterion=problem.criterion,
    )
