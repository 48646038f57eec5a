"""Per-vehicle gains (``design --per-vehicle``): one vehicle at a time, front to back.

On MPF nobody listens backwards, so follower i's verdicts (its own loop, ``P_i/P_{i-1}``,
``E_i/E_{i-1}``, its ``||H_l||∞ <= 1/r_i``) depend only on the gains of vehicles 1..i. The
platoon is designed front to back: vehicle i's gains are searched (coarse grid screened on a
coarse frequency grid, the best evaluated exactly, Nelder-Mead on the exact value) with
vehicles 1..i-1 fixed, over every scenario (τ, Δ). Among feasible gains the one with the
largest delay headroom and the smallest ``||P_i/P_0||∞`` is kept (the margin objective's J
for one vehicle). The recursion is the heterogeneous form of
:mod:`platoonlab.analysis.mpf_batch`: ``P_i = Σ_l H_l^{(r_i)}(gains_i) P_{i-l}``, with every
vehicle's H_l from eq. ``transfer_function_H`` with its own gains (shared τ and h).

Greedy front to back is a heuristic for the joint problem: a vehicle's choice can make a later
one infeasible; the headway bisection of :mod:`platoonlab.analysis.design_search` runs on top of it,
and every design is verified by the full ``analyze``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.optimize import minimize

from platoonlab.analysis.design_box import free_gains, from_unit, grid_axes, to_unit
from platoonlab.analysis.design_problem import GAINS, DesignProblem
from platoonlab.analysis.design_score import FEASIBLE_TOL
from platoonlab.analysis.frequency import hinf_h_l, magnitude_h_l
from platoonlab.analysis.interconnection import LIMIT_PHASES, OMEGA_LIMIT
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.mpf_batch import COARSE_GRID, COARSE_PHASES, FloatArray
from platoonlab.analysis.peaks import OMEGA_MAX, hinf, log_grid

ComplexArray = npt.NDArray[np.complex128]
Gains = tuple[float, float, float]
GainArrays = tuple[FloatArray, FloatArray, FloatArray]

TOP_EXACT = 12  # screened candidates evaluated exactly per vehicle
ALTERNATIVES = 2  # further feasible candidates per vehicle kept for backtracking
NODE_BUDGET = 7  # vehicle searches per headway (3 followers: 1 + 2 + 4 at most)


@dataclass(frozen=True)
class _Ctx:
    """What every vehicle step shares: scenarios (1, M), headway, r, own-state delay."""

    tau: FloatArray
    delay: FloatArray
    h: float
    r: int
    own: bool


def _positions(
    ctx: _Ctx,
    gains: list[GainArrays],
    w: FloatArray,
    z: ComplexArray | None,
) -> list[ComplexArray]:
    """``P_0..P_i`` over P_0 at ``w``; ``gains[j-1]`` are follower j's (kp, kv, ka) arrays."""
    tau, dl = ctx.tau[..., None], ctx.delay[..., None]
    s = 1j * w
    s2 = s * s
    e = np.exp(-s * dl) if z is None else z
    own = e if ctx.own else 1.0
    lag = (tau * s + 1.0) * s2
    pos: list[ComplexArray] = [np.ones(np.broadcast_shapes(np.shape(s), tau.shape), complex)]
    for i, (kp_i, kv_i, ka_i) in enumerate(gains, start=1):
        kp, kv, ka = kp_i[..., None], kv_i[..., None], ka_i[..., None]
        ri = min(ctx.r, i)
        base = ka * s2 + kv * s + kp
        kphs = kp * ctx.h * s
        acc = base * pos[i - ri]
        for l in range(1, ri):  # noqa: E741 - the paper's index l
            acc = acc + (base - (ri - l) * kphs) * pos[i - l]
        pos.append(e * acc / (lag + ri * own * (base + kphs)))
    return pos


def _columns(ctx: _Ctx, gains: list[GainArrays], w: FloatArray,
             z: ComplexArray | None = None) -> FloatArray:  # fmt: skip
    """|P_i/P_{i-1}|, |E_i/E_{i-1}| (NaN-free; 0 when i = 1) and |P_i/P_0| of the last vehicle."""
    pos = _positions(ctx, gains, w, z)
    i = len(gains)
    hs = ctx.h * 1j * w
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        p_ratio = np.abs(pos[i] / pos[i - 1])
        if i >= 2:
            e_i = pos[i - 1] - (1.0 + hs) * pos[i]
            e_prev = pos[i - 2] - (1.0 + hs) * pos[i - 1]
            e_ratio = np.abs(e_i / e_prev)
        else:
            e_ratio = np.zeros_like(p_ratio)
        cols = np.stack(np.broadcast_arrays(p_ratio, e_ratio, np.abs(pos[i])), axis=-1)
    out: FloatArray = np.where(np.isnan(cols), np.inf, cols)
    return out


def _step_scores(
    problem: DesignProblem,
    ctx: _Ctx,
    prefix: list[Gains],
    cand: FloatArray,  # (G, 3)
    exact: bool,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Vehicle i = len(prefix) + 1 with gains ``cand``: (value, slack, per-scenario slack,
    own-loop delay margin per scenario [s])."""
    i = len(prefix) + 1
    ri = min(ctx.r, i)
    kp, kv, ka = (cand[:, k : k + 1] for k in range(3))
    fixed: list[GainArrays] = [
        (np.full((1, 1), g[0]), np.full((1, 1), g[1]), np.full((1, 1), g[2])) for g in prefix
    ]
    gains: list[GainArrays] = [*fixed, (kp, kv, ka)]
    loop = loop_stability(tau=ctx.tau, kp=kp, kv=kv, ka=ka, h=ctx.h, delay=ctx.delay, r=ri,
                          delay_own_state=ctx.own)  # fmt: skip
    top = max(OMEGA_MAX, 10.0 * float(np.max((1.0 + ri * cand[:, 2]) / ctx.tau.min())))
    shape = np.broadcast_shapes(kp.shape, ctx.tau.shape)
    theta = np.linspace(0, 2 * np.pi, LIMIT_PHASES if exact else COARSE_PHASES, endpoint=False)
    limit = _columns(ctx, gains, np.full(theta.size, OMEGA_LIMIT), np.exp(-1j * theta)).max(-2)
    if exact:

        def magnitude(w: FloatArray) -> FloatArray:
            if w.strides[-2] == 0:
                return np.moveaxis(_columns(ctx, gains, w[..., 0, :]), -1, -2)
            g1: list[GainArrays] = [(a[..., None], b[..., None], c[..., None]) for a, b, c in gains]
            c1 = _Ctx(ctx.tau[..., None], ctx.delay[..., None], ctx.h, ctx.r, ctx.own)
            vals = _columns(c1, g1, w)  # S + (3, K, 3)
            return np.moveaxis(np.diagonal(vals, axis1=-3, axis2=-1), -1, -2)

        at0 = np.zeros((*shape, 3))
        at0[..., 2] = 1.0
        peak = hinf(magnitude, (*shape, 3), grid=log_grid(hi=top), at_zero=at0).norm
        spec = np.zeros(shape)
        for l in range(1, ri + 1):  # noqa: E741
            n = hinf_h_l(tau=ctx.tau, kp=kp, kv=kv, ka=ka, h=ctx.h, delay=ctx.delay, r=ri, l=l,
                         delay_own_state=ctx.own).norm  # fmt: skip
            spec = np.maximum(spec, ri * n)
    else:
        grid = np.concatenate([COARSE_GRID, [top]])
        peak = _columns(ctx, gains, grid).max(axis=-2)
        spec = np.zeros(shape)
        for l in range(1, ri + 1):  # noqa: E741
            with np.errstate(divide="ignore", invalid="ignore"):
                mag = magnitude_h_l(
                    COARSE_GRID, tau=ctx.tau[..., None], kp=kp[..., None], kv=kv[..., None],
                    ka=ka[..., None], h=np.full(1, ctx.h), delay=ctx.delay[..., None],
                    r=np.full(1, float(ri)), l=np.full(1, float(l)), delay_own_state=ctx.own,
                )  # fmt: skip
            spec = np.maximum(spec, ri * np.nan_to_num(mag, nan=np.inf).max(axis=-1))
    peak = np.maximum(peak, limit)
    m_pos, m_err, last = 1.0 - peak[..., 0], 1.0 - peak[..., 1], peak[..., 2]
    m_spec = 1.0 - spec
    crit = problem.criterion.value
    m = {"position": m_pos, "error": m_err if i >= 2 else np.full(shape, np.inf),
         "paper": m_spec}  # fmt: skip
    m["all"] = np.minimum(np.minimum(m["position"], m["error"]), m["paper"])
    margin = np.where(loop.stable, m[crit], -np.inf)
    slack = margin - problem.min_margin + FEASIBLE_TOL
    if problem.min_delay_margin > 0:
        dm = (loop.delay_margin - problem.min_delay_margin) / problem.min_delay_margin
        slack = np.minimum(slack, np.where(loop.stable, dm, -np.inf))
    with np.errstate(divide="ignore"):
        m_d = np.where(np.isinf(loop.delay_margin), 1.0, 1.0 - ctx.delay / loop.delay_margin)
    w = problem.weights
    j = w.delay * m_d.min(axis=1) - w.peak * (np.max(last, axis=1) - 1.0)
    worst = slack.min(axis=1)
    value = np.where(worst >= 0, 1.0 + np.tanh(np.nan_to_num(j, nan=-10.0)), worst)
    return value, worst, slack, loop.delay_margin


def _vehicle(problem: DesignProblem, ctx: _Ctx, prefix: list[Gains]) -> list[tuple[Gains, float]]:
    """Ranked gains for the next vehicle with their exact slack: the Nelder-Mead-refined best
    first, then up to ``ALTERNATIVES`` other feasible screened candidates (for backtracking)."""
    axes = grid_axes(problem)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    coarse, _, _, _ = _step_scores(problem, ctx, prefix, grid, exact=False)
    top = grid[np.argsort(-coarse, kind="stable")[:TOP_EXACT]]
    val, slack, _, _ = _step_scores(problem, ctx, prefix, top, exact=True)
    order = np.argsort(-val, kind="stable")
    k = int(order[0])
    g0, v0, s0 = top[k], float(val[k]), float(slack[k])
    free = free_gains(problem)
    if free and math.isfinite(v0):
        u0 = to_unit(problem, g0)

        def gains_of(x: FloatArray) -> FloatArray:
            u = u0.copy()
            u[free] = x
            return from_unit(problem, u)

        def cost(x: FloatArray) -> float:
            v = float(_step_scores(problem, ctx, prefix, gains_of(x)[None, :], True)[0][0])
            return -v if math.isfinite(v) else 1e6

        x0 = u0[free]
        simplex = np.clip(np.vstack([x0] + [x0 + 0.04 * row for row in np.eye(len(free))]), 0, 1)
        res = minimize(cost, x0, method="Nelder-Mead", bounds=[(0.0, 1.0)] * len(free),
                       options={"maxfev": problem.refine_iterations, "initial_simplex": simplex,
                                "xatol": 1e-5, "fatol": 1e-7})  # fmt: skip
        if -float(res.fun) > v0:
            g0 = gains_of(np.asarray(res.x))
            s0 = float(_step_scores(problem, ctx, prefix, g0[None, :], True)[1][0])
    out = [((float(g0[0]), float(g0[1]), float(g0[2])), s0)]
    for j in order[1:]:
        if len(out) > ALTERNATIVES or slack[j] < 0:
            break
        out.append(((float(top[j][0]), float(top[j][1]), float(top[j][2])), float(slack[j])))
    return out


def sequential(
    problem: DesignProblem, h: float, scen: tuple[FloatArray, FloatArray], n: int, r: int
) -> tuple[list[Gains], float, int]:
    """Gains of followers 1..n-1 at headway ``h``: (gains, worst slack, first failing vehicle
    or 0). Depth-first, front to back; a vehicle that cannot be made feasible sends the search
    back to the previous vehicle's next candidate, within ``NODE_BUDGET`` vehicle searches."""
    ctx = _Ctx(scen[0][None, :], scen[1][None, :], h, r, problem.config.controller.delay_own_state)
    budget = [NODE_BUDGET]
    closest: list[tuple[int, float, list[Gains]]] = []  # (vehicles placed, slack, gains)

    def dfs(prefix: list[Gains], worst: float) -> list[Gains] | None:
        if len(prefix) == n - 1:
            return prefix
        if budget[0] <= 0:
            return None
        budget[0] -= 1
        for g, slack in _vehicle(problem, ctx, prefix):
            closest.append((len(prefix) + (slack >= 0), min(worst, slack), [*prefix, g]))
            if slack < 0:
                continue
            found = dfs([*prefix, g], min(worst, slack))
            if found is not None:
                return found
        return None

    found = dfs([], math.inf)
    if found is not None:
        return found, min(c[1] for c in closest if c[2] == found[: len(c[2])]), 0
    _placed, slack, gains = max(closest, key=lambda c: (c[0], c[1]))
    return gains, min(slack, -1e-12), len(gains)


def chain(
    problem: DesignProblem,
    gains: list[Gains],
    h: float,
    scen: tuple[FloatArray, FloatArray],
    r: int,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact per-scenario slack (V, M) and delay margin (V, M) of fixed per-vehicle gains, and
    the margin of the criterion (V, M)."""
    ctx = _Ctx(scen[0][None, :], scen[1][None, :], h, r, problem.config.controller.delay_own_state)
    slacks, margins = [], []
    for i in range(1, len(gains) + 1):
        _, _, per, dm = _step_scores(problem, ctx, gains[: i - 1], np.array([gains[i - 1]]), True)
        slacks.append(per[0])
        margins.append(dm[0])
    sl = np.array(slacks)
    return sl, np.array(margins), sl + problem.min_margin - FEASIBLE_TOL


__all__ = ["GAINS", "chain", "sequential"]
