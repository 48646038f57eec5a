"""The robust check of a design: its exact worst case over the fine scenario grid (every
range on ``ROBUST_POINTS`` points), refined around the worst point on a 5 × 5 zoom."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from platoonlab.analysis.design_points import Evaluation, Point, Scenario
from platoonlab.analysis.design_problem import DesignProblem
from platoonlab.analysis.design_score import ROBUST_POINTS, evaluate_point, scenario_grid
from platoonlab.analysis.mpf_batch import FloatArray


def robust_check(problem: DesignProblem, point: Point) -> tuple[Evaluation, Scenario]:
    """The exact worst case of ``point`` on the fine scenario grid, refined around it."""
    fine = scenario_grid(problem, ROBUST_POINTS)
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
