"""The largest Bernoulli loss for which mean-square *string* stability holds.

:mod:`~platoonlab.analysis.mean_square` gives ``loss_margin``, the largest uniform loss
probability q (every link) with mean-square stability. String stability in mean square
(``ms_string_stable``) asks more: mean-square stability and every spacing gain
``sup_ω sqrt(E|e_i|² / E|e_(i-1)|²) <= 1`` (i >= 2,
:mod:`~platoonlab.analysis.mean_square_gain`). Loss moves each gain (it adds the
fluctuation terms of the held copies and changes the mean loop), so the gain of follower i
crosses 1 at its own loss probability ``q*_i``:

    q*_i = sup { q : for every q' in [0, q): ρ₂(q') < 1 and gain_i(q') <= 1 }

and the platoon's ``ms_string_loss_margin`` is ``min_i q*_i``. Each is found as
``loss_margin`` is: a scan of q on :data:`STRING_SCAN` points of [0, LOSS_TOP] (every
follower's gains from one evaluation), then bisection to
:data:`~platoonlab.analysis.mean_square.LOSS_TOL` between the last grid point that holds
and the first that fails. The scan stops at the mean-square ``loss_margin`` (beyond it
there are no stationary moments) and once every follower has failed. A gain that exceeds 1
only inside one scan cell and comes back is not seen; 1 means every scanned q holds.
0 means the loop is not mean-square string stable without loss already.

A fixed point the gains cannot be solved for (GMRES fails next to the mean-square boundary,
:func:`~platoonlab.analysis.mean_square_gain.adjoint`) counts as a failure: the margin is
then a lower bound, said in the notes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.analysis import mean_square_gain as msg
from platoonlab.analysis.mean_square import (
    GAIN_TOL,
    LOSS_TOL,
    LOSS_TOP,
    STABLE_TOL,
    JumpSystem,
    second_moment_radius,
    uniform,
)
from platoonlab.analysis.peaks import log_grid
from platoonlab.analysis.sampled_model import SampledSpec
from platoonlab.errors import AnalysisError

B = npt.NDArray[np.bool_]

CLOSE = 1e-3
"""A grid sup this close below 1 is refined before it counts as holding [-]: the golden
refinement of a peak between the grid's points (60 per decade) moves it by less."""

STRING_SCAN = 10
"""Grid points of the scan on [0, LOSS_TOP] [-]: every point costs one evaluation of all
the gains (about 1-5 s on the paper's platform), half the stability scan's density."""


@dataclass(frozen=True)
class StringLossMargin:
    """``overall`` = min of ``per_vehicle``: follower index i (>= 2) -> its ``q*_i``."""

    overall: float
    per_vehicle: tuple[tuple[int, float], ...]
    evaluations: int  # loss probabilities whose gains were computed [-]
    unsolved: bool  # some evaluation's fixed point failed (counted as a failure)

    def to_dict(self) -> dict[str, Any]:
        return {
            "overall": self.overall,
            "per_vehicle": [{"index": i, "loss_margin": q} for i, q in self.per_vehicle],
            "evaluations": self.evaluations,
            "lower_bound_only": self.unsolved,
        }


def spacing_holds(adj: msg.Adjoint) -> B:
    """Whether each spacing gain ``E_i/E_(i-1)`` (i >= 2) is <= 1 at ``adj``'s loss.

    The gains on :func:`~platoonlab.analysis.mean_square_gain.gain_peaks`' grid decide
    alone when one exceeds 1 (then the sup does) or every one stays below 1 - CLOSE; only
    a follower within CLOSE of 1 needs the refined peak (most of the cost).
    """
    top = adj.fj.nyquist * (1.0 - 1e-6)
    grid = log_grid(lo=min(msg.OMEGA_LOW, top / 10.0), hi=top, per_decade=msg.PER_DECADE)
    grid_max = np.max(msg.gains(adj, grid)[1], axis=0)
    out = np.asarray(grid_max <= 1.0 + GAIN_TOL, dtype=np.bool_)
    if np.any(out & (grid_max > 1.0 - CLOSE)):
        out = np.asarray(msg.gain_peaks(adj).spacing.norm <= 1.0 + GAIN_TOL, dtype=np.bool_)
    return out


def string_loss_margin(
    spec: SampledSpec, js: JumpSystem, stable_margin: float
) -> StringLossMargin | None:
    """:class:`StringLossMargin` of ``spec`` under uniform Bernoulli loss; ``js`` its
    followers' jump system and ``stable_margin`` its mean-square ``loss_margin``. None for
    fewer than three vehicles (there is no spacing gain)."""
    if spec.n < 3:
        return None
    fj = msg.forced_jump(spec)
    links = len(spec.links)
    cache: dict[float, B] = {}
    unsolved = False

    def holds(q: float) -> B:
        """Which followers i = 2..N-1 hold at uniform loss ``q`` (mean-square stability
        included)."""
        nonlocal unsolved
        if q in cache:
            return cache[q]
        fail = np.zeros(spec.n - 2, dtype=np.bool_)
        if q > stable_margin and second_moment_radius(js, uniform(js, q)) > 1.0 - STABLE_TOL:
            out = fail
        else:
            try:
                out = spacing_holds(msg.adjoint(fj, np.full(links, q)))
            except AnalysisError:
                unsolved = True
                out = fail
        cache[q] = out
        return out

    margins: dict[int, float] = {}
    first = holds(0.0)
    for j, ok in enumerate(first):
        if not ok:
            margins[j] = 0.0
    prev = 0.0
    top = min(LOSS_TOP, stable_margin + LOSS_TOL) if stable_margin < 1.0 else LOSS_TOP
    for q in np.linspace(0.0, LOSS_TOP, STRING_SCAN + 1)[1:]:
        if len(margins) == spec.n - 2:
            break
        qq = float(min(q, top))
        now = holds(qq)
        for kk in np.flatnonzero(~now):
            k = int(kk)
            if k in margins:
                continue
            good, bad = prev, qq
            while bad - good > LOSS_TOL:
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if holds(mid)[k] else (good, mid)
            margins[k] = good
        if qq >= top:
            break
        prev = qq
    for k in range(spec.n - 2):
        margins.setdefault(k, 1.0 if top >= LOSS_TOP else stable_margin)
    per = tuple((k + 2, margins[k]) for k in range(spec.n - 2))
    return StringLossMargin(
        overall=min(q for _, q in per),
        per_vehicle=per,
        evaluations=len(cache),
        unsolved=unsolved,
    )
