"""The design figure's data: the feasible kp-kv region at the design's ka and h."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.design_points import Point
from platoonlab.analysis.design_score import START_POINTS, scenario_grid, score
from platoonlab.analysis.mpf_batch import FloatArray

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from platoonlab.analysis.design import DesignResult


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
    scen = scenario_grid(problem, START_POINTS)
    hh = np.full(g.shape[0], pt.h)
    coarse = score(problem, g, hh, scen, exact=False)
    ok = coarse.slack >= 0
    if ok.any():
        exact = score(problem, g[ok], hh[ok], scen, exact=True)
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
