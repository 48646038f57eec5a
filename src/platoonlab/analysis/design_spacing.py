"""The spacing-error limit as a constraint of the design search (``--max-spacing-error M``).

The exact verdicts bound ratios of responses; how far a follower strays from its desired gap
under the config's own leader profile (e.g. the paper's -0.2 m/s² brake-to-stop) is a
time-domain quantity of the whole nonlinear loop (limits, the leader's stop, the comms), so
the simulator computes it: each candidate's designed config is one run of
:func:`platoonlab.sim.run_batch` (all candidates of a stage in one batch, the lockstep path),
and its largest ``|e_i(t)|`` over every follower enters the candidate's slack as

    (M - max_i ||e_i||∞) / M          (minus 1 after a collision),

at the config's own τ and Δ (the scenario the leader profile is simulated in). It acts
twice in the search (:mod:`platoonlab.analysis.design_search`): as a filter on the screened
grid (the best ``SPACING_SCREEN`` candidates the screen lets through are simulated, and
those that break the limit drop below every candidate that may not), so the few candidates
evaluated exactly are ones that can meet it; and in every exact score of an internally
stable candidate, Nelder-Mead's included (an infeasible candidate is scored by its worst
term, so the search climbs towards candidates that meet both). Results are cached per
candidate for one design, as the search revisits points.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from platoonlab.analysis.design_points import Point, designed_config
from platoonlab.analysis.mpf_batch import FloatArray
from platoonlab.config import Config

Key = tuple[float, ...]


@dataclass
class SpacingLimit:
    """``|e_i(t)| <= limit`` [m] for every follower in the simulation of ``config``'s leader
    profile; simulated spacing errors cached by candidate (gains and headway)."""

    config: Config = field(repr=False)
    limit: float  # [m]
    runs: int = 0  # simulations done (for the report)
    _cache: dict[Key, tuple[float, bool]] = field(default_factory=dict, repr=False)

    def errors(self, points: Sequence[Point]) -> FloatArray:
        """Largest |spacing error| of any follower [m] per point (inf after a collision)."""
        return self._run(points)[0]

    def slack(self, points: Sequence[Point]) -> FloatArray:
        """``(limit - error) / limit`` per point: >= 0 where the limit holds. A collision
        scores its error up to the collision minus 1, finite so the local search still
        sees which way is better, and below any run without one of similar error."""
        return self._run(points)[1]

    def _run(self, points: Sequence[Point]) -> tuple[FloatArray, FloatArray]:
        keys = [_key(p) for p in points]
        todo = {k: p for k, p in zip(keys, points, strict=True) if k not in self._cache}
        if todo:
            from platoonlab.sim import run_batch

            configs = [designed_config(self.config, p) for p in todo.values()]
            batch = run_batch(configs)
            emax = batch.metric("max_abs_spacing_error")[:, 1:].max(axis=1)
            hit = batch.collision_vehicle >= 0
            for k, e, c in zip(todo, emax, hit, strict=True):
                self._cache[k] = (float(e), bool(c))
            self.runs += len(todo)
        runs = [self._cache[k] for k in keys]
        errors = np.array([math.inf if c else e for e, c in runs], dtype=np.float64)
        slack = np.array(
            [(self.limit - e) / self.limit - (1.0 if c else 0.0) for e, c in runs],
            dtype=np.float64,
        )
        return errors, slack


def _key(p: Point) -> Key:
    return (p.kp, p.kv, p.ka, p.h, *(x for g in p.vehicles for x in g))
