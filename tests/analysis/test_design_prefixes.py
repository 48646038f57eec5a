"""``design --gains per-vehicle --robust platoon.vehicles=2:N``: one gain set per follower
for the largest platoon, every smaller platoon using its first followers' gains.

On MPF nobody listens backwards, so a platoon of n vehicles is the prefix of the N-vehicle
one: designing followers 1..N-1 front to back makes every n in 2..N hold. Checked at random
sizes inside the range by an independent :func:`platoonlab.analysis.analyze` (the general
interconnection of every vehicle) of the truncated config.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoonlab.analysis import analyze
from platoonlab.analysis.criteria import StringCriterion, verdict
from platoonlab.analysis.design import DesignResult, design, designed_config
from platoonlab.analysis.design_problem import DEFAULT_BOUNDS, DesignProblem, GainMode, Range
from platoonlab.config import load_config

PAPER = Path(__file__).parents[2] / "examples" / "paper_tpf.toml"
SIZES = (2, 6)  # --robust platoon.vehicles=2:6


@pytest.fixture(scope="module")
def prefixes() -> DesignResult:
    # The paper's vehicles and gains, predecessor following, a 3-vehicle config: the design
    # is for 6 vehicles, above the config's own size.
    config = load_config(PAPER).replace({"platoon.predecessors": 1, "platoon.vehicles": 3})
    problem = DesignProblem(
        config,
        criterion=StringCriterion.ALL,
        gains=GainMode.PER_VEHICLE,
        resolution=6,
        robust=(Range("vehicles", *SIZES),),
        bounds={**DEFAULT_BOUNDS, "h": (0.3, 3.0)},
    )
    return design(problem)


@pytest.mark.slow
def test_the_design_is_for_the_largest_platoon(prefixes: DesignResult) -> None:
    assert prefixes.feasible, prefixes.reason
    point = prefixes.design.point
    assert len(point.vehicles) == SIZES[1] - 1
    assert prefixes.config.n == SIZES[1]  # the written config: 6 vehicles, 5 gain rows
    assert len(set(point.vehicles)) > 1  # one set per follower, not one shared
    sizes = {v.scenario.vehicles for v in prefixes.verifications}
    assert {SIZES[0], 3, SIZES[1]} <= sizes  # range ends and the config's size, verified
    assert all(v.holds for v in prefixes.verifications)


@pytest.mark.slow
def test_every_prefix_holds_at_random_sizes(prefixes: DesignResult) -> None:
    point = prefixes.design.point
    rng = np.random.default_rng(2026)
    for n in rng.choice(np.arange(SIZES[0], SIZES[1] + 1), size=3, replace=False):
        config = designed_config(prefixes.problem.config, point, int(n))
        assert config.n == n
        assert [v.gains.kp for v in config.vehicles[1:]] == [g[0] for g in point.vehicles[: n - 1]]
        report = analyze(config, StringCriterion.ALL)
        assert report.internally_stable, n
        for crit in (StringCriterion.ERROR, StringCriterion.POSITION, StringCriterion.PAPER):
            assert verdict(report, crit).holds is not False, (n, crit)
        assert verdict(report, StringCriterion.ALL).holds, n
