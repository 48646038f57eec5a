"""The search at one headway and the headway scan (see :mod:`platoonlab.analysis.design`).

At one headway (``best_at``): a coarse grid over the gain box screened with the coarse
frequency grid (each screened margin is an upper bound, so a rejected set is truly
rejected), a finer grid around the best cells, the best few evaluated exactly, then
Nelder-Mead (scipy) on the exact value in the box normalised to [0, 1]^3. The headway
objective scans h on a log grid and bisects between the last infeasible and the first
feasible headway (``shortest_headway``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy.optimize import minimize

from platoonlab.analysis.design_box import free_gains, from_unit, grid_axes, to_unit
from platoonlab.analysis.design_points import Point
from platoonlab.analysis.design_problem import DesignProblem
from platoonlab.analysis.design_score import design_r, score, search_value
from platoonlab.analysis.mpf_batch import FloatArray

Progress = Callable[[str], None]
"""Called with a short description after each step of the search."""

SCAN_POINTS = 8  # log-spaced headways of the first scan
TOP_EXACT = 16  # screened candidates evaluated exactly
SPACING_SCREEN = 128  # best screened candidates simulated for --max-spacing-error


def best_at(
    problem: DesignProblem,
    h: float,
    scen: tuple[FloatArray, FloatArray],
    refine: bool,
) -> tuple[FloatArray, float, float]:
    """The best gains (3,) at headway ``h``, their exact value and the best screened one."""
    axes = grid_axes(problem)
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    hh = np.full(grid.shape[0], h)
    coarse = _spacing_filter(problem, grid, search_value(score(problem, grid, hh, scen, False)), h)
    # Finer grids around the best coarse cells (one coarse step either side).
    step = 1.0 / max(problem.resolution - 1, 1)
    free = free_gains(problem)
    local = []
    for k in np.argsort(-coarse)[:3]:
        u0 = to_unit(problem, grid[k])
        offs = np.linspace(-step, step, 5)
        mesh = np.stack(np.meshgrid(*([offs] * len(free)), indexing="ij"), -1).reshape(
            -1, len(free)
        )
        u = np.repeat(u0[None, :], mesh.shape[0], axis=0)
        u[:, free] += mesh
        local.append(from_unit(problem, u))
    fine = np.concatenate(local)
    fine_v = search_value(score(problem, fine, np.full(fine.shape[0], h), scen, exact=False))
    fine_v = _spacing_filter(problem, fine, fine_v, h)
    cand = np.concatenate([grid, fine])
    vals = np.concatenate([coarse, fine_v])
    top = cand[np.argsort(-vals, kind="stable")[:TOP_EXACT]]
    exact = search_value(score(problem, top, np.full(top.shape[0], h), scen, exact=True))
    best = int(np.argmax(exact))
    g, val = top[best], float(exact[best])
    if refine and free and np.isfinite(val):
        g, val = nelder_mead(problem, g, val, h, scen)
    return g, val, float(vals.max())


def _spacing_filter(
    problem: DesignProblem, cand: FloatArray, vals: FloatArray, h: float
) -> FloatArray:
    """Screened values with the spacing-error limit (:mod:`~platoonlab.analysis.design_spacing`):
    the best ``SPACING_SCREEN`` candidates the screen lets through are simulated in one batch,
    and those that break the limit score their (negative) spacing slack instead."""
    if problem.spacing is None:
        return vals
    pick = [int(k) for k in np.argsort(-vals, kind="stable")[:SPACING_SCREEN] if vals[k] >= 0]
    if not pick:
        return vals
    term = problem.spacing.slack([Point.of(cand[k], h) for k in pick])
    out = vals.copy()
    out[pick] = np.where(term < 0, term, vals[pick])
    return out


def nelder_mead(
    problem: DesignProblem,
    g0: FloatArray,
    v0: float,
    h: float,
    scen: tuple[FloatArray, FloatArray],
) -> tuple[FloatArray, float]:
    free = free_gains(problem)
    u0 = to_unit(problem, g0)

    def gains(x: FloatArray) -> FloatArray:
        u = u0.copy()
        u[free] = x
        return from_unit(problem, u)

    def cost(x: FloatArray) -> float:
        g = gains(np.asarray(x))[None, :]
        v = float(search_value(score(problem, g, np.array([h]), scen, exact=True))[0])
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


def round_up(x: float, step: float) -> float:
    return math.ceil(x / step - 1e-9) * step


Probe = Callable[[float], tuple[FloatArray, float]]
"""h -> (gains, value): value >= 0 when feasible."""


def homogeneous_probe(
    problem: DesignProblem, scen: tuple[FloatArray, FloatArray]
) -> tuple[Probe, Callable[[FloatArray, float], tuple[FloatArray, float]]]:
    def probe(h: float) -> tuple[FloatArray, float]:
        g, val, screened = best_at(problem, h, scen, refine=False)
        if val < 0 <= screened and math.isfinite(val):  # the screen saw hope: refine
            g, val = nelder_mead(problem, g, val, h, scen)
        return g, val

    def finish(g: FloatArray, h: float) -> tuple[FloatArray, float]:
        return nelder_mead(problem, g, -math.inf, h, scen)

    return probe, finish


def per_vehicle_probe(
    problem: DesignProblem, scen: tuple[FloatArray, FloatArray]
) -> tuple[Probe, Callable[[FloatArray, float], tuple[FloatArray, float]]]:
    from platoonlab.analysis.design_vehicles import sequential

    n, r = problem.vehicles, design_r(problem.config)  # the largest platoon: every prefix

    def probe(h: float) -> tuple[FloatArray, float]:
        gains, slack, _ = sequential(problem, h, scen, n, r)
        if problem.spacing is not None and slack >= 0:  # the whole chain, simulated
            point = Point.of(np.array(gains), h, n - 1)
            slack = min(slack, float(problem.spacing.slack([point])[0]))
        return np.array(gains), slack

    return probe, lambda _g, h: probe(h)


def shortest_headway(
    problem: DesignProblem,
    scen: tuple[FloatArray, FloatArray],
    tried: list[tuple[float, bool]],
    say: Progress,
) -> tuple[FloatArray, float, bool]:
    """Scan then bisect h; returns the re-centred gains at the shortest feasible h."""
    lo, hi = problem.bounds["h"]
    closest: list[tuple[float, FloatArray, float]] = []  # (score, gains, h)
    probe, finish = (per_vehicle_probe if problem.per_vehicle else homogeneous_probe)(problem, scen)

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
    h_final = round_up(h_ok, 1e-3)
    g_fin, val = finish(g_ok, h_final)
    if val < 0:  # not re-confirmed at the rounded headway: keep the bisection's own point
        g_fin, h_final = g_ok, h_ok
    say(f"shortest headway {h_final:.4g} s")
    return g_fin, h_final, True
