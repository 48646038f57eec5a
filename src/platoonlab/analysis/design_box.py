"""The gain box of a design: the search grid over the bounds (log in kp) and the map of the
box to the unit cube [0, 1]^3 in which the local refinement moves. A gain whose bounds
coincide is fixed: one grid value, 0 in the cube, and not a free coordinate."""

from __future__ import annotations

import numpy as np

from platoonlab.analysis.design_problem import GAINS, DesignProblem
from platoonlab.analysis.mpf_batch import FloatArray


def grid_axes(problem: DesignProblem) -> list[FloatArray]:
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


def to_unit(problem: DesignProblem, g: FloatArray) -> FloatArray:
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


def from_unit(problem: DesignProblem, u: FloatArray) -> FloatArray:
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


def free_gains(problem: DesignProblem) -> list[int]:
    return [k for k, n in enumerate(GAINS) if problem.bounds[n][1] > problem.bounds[n][0]]
