"""``design --max-spacing-error``: the simulated spacing-error limit is a constraint of the
search, not only a check of its result.

Issue 17: the paper's gains let vehicle 1 hit the leader under the example's -0.2 m/s²
brake-to-stop. The unconstrained design that maximises the exact margins at the paper's
h = 0.78 s collides too; with the limit in the search the design keeps every spacing error
below it, checked by an independent :func:`platoonlab.simulate` of the written config.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab import simulate
from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.design import design
from platoonlab.analysis.design_problem import DesignProblem, GainMode, Objective
from platoonlab.config import Config, load_config

PAPER = Path(__file__).parents[2] / "examples" / "paper_tpf.toml"
LIMIT = 0.6  # [m]


def _worst_spacing_error(config: Config) -> tuple[float, bool]:
    """Largest |e_i(t)| of any follower [m] and whether the run collided."""
    run = simulate(config)
    errors = [m["max_abs_spacing_error"] for m in run.vehicle_metrics if m["vehicle"] > 0]
    return max(errors), bool(run.collisions)


def _problem(limit: float | None) -> DesignProblem:
    return DesignProblem(
        load_config(PAPER),
        criterion=StringCriterion.ERROR,
        objective=Objective.MARGIN,
        gains=GainMode.SHARED,
        resolution=6,
        max_spacing_error=limit,
    )


@pytest.mark.slow
def test_the_limit_moves_the_optimum_and_an_independent_simulation_agrees() -> None:
    free = design(_problem(None))
    assert free.feasible
    error, collided = _worst_spacing_error(free.config)
    assert collided or error > LIMIT  # the unconstrained optimum breaks the limit
    held = design(_problem(LIMIT))
    assert held.feasible, held.reason
    assert held.design.point != free.design.point
    error, collided = _worst_spacing_error(held.config)
    assert not collided
    assert error <= LIMIT
    assert held.design.max_spacing_error == pytest.approx(error, rel=1e-12)
    assert held.problem.spacing is not None
    assert held.problem.spacing.runs > 0
    # and the exact verdicts still hold in the full analyze
    assert all(v.holds for v in held.verifications)


@pytest.mark.slow
def test_an_unreachable_limit_is_infeasible_and_named() -> None:
    res = design(_problem(0.001))
    assert not res.feasible
    assert "--max-spacing-error 0.001 m" in res.reason
    assert res.design.max_spacing_error is not None
    assert res.design.max_spacing_error > 0.001
