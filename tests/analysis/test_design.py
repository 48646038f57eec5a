"""``analysis.design``: exact designs, Xiao-Darbha-Gao, infeasibility, robustness.

Every design is checked in an *independent* :func:`platoonlab.analysis.analyze` (the general
interconnection of every vehicle), not by the closed forms the search uses.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from analysis_configs import make_config
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from platoonlab.analysis import analyze
from platoonlab.analysis.criteria import StringCriterion, verdict
from platoonlab.analysis.design import DesignResult, design, designed_config
from platoonlab.analysis.design_problem import DEFAULT_BOUNDS, DesignProblem, GainMode, Range
from platoonlab.analysis.mpf_batch import Batch, evaluate
from platoonlab.config import load_config

PAPER = Path(__file__).parents[2] / "examples" / "paper_tpf.toml"


def _bounds(**kw: tuple[float, float]) -> dict[str, tuple[float, float]]:
    return {**DEFAULT_BOUNDS, **kw}


@pytest.mark.parametrize(
    ("kp", "kv", "ka", "h", "delay"),
    [(0.1, 0.61, 0.41, 0.78, 0.05), (0.3, 1.2, 0.9, 0.5, 0.1), (0.05, 0.4, 0.0, 2.0, 0.0)],
)
def test_batch_verdicts_equal_the_interconnection(
    kp: float, kv: float, ka: float, h: float, delay: float
) -> None:
    # The closed-form recursion of mpf_batch against analyze's general interconnection.
    cfg = make_config(n=5, r=2, kp=kp, kv=kv, ka=ka, h=h, delay=delay)
    rep = analyze(cfg)
    v = evaluate(Batch.of(tau=0.9, kp=kp, kv=kv, ka=ka, h=h, delay=delay, n=5, r=2), exact=True)
    assert bool(v.internally_stable[0]) == rep.internally_stable
    assert v.delay_margin[0] == pytest.approx(rep.delay_margin, rel=1e-6)
    pos = [x.position_ratio.norm for x in rep.vehicles]
    err = [x.spacing_ratio.norm for x in rep.vehicles if x.spacing_ratio is not None]
    np.testing.assert_allclose(v.position[0], pos, rtol=1e-6)
    np.testing.assert_allclose(v.spacing[0], err, rtol=1e-6)


@pytest.fixture(scope="module")
def paper_design() -> DesignResult:
    """The paper's τ = 0.9 s, Δ = 0.05 s, r = 2 (table two_pf_parameters), criterion paper."""
    cfg = load_config(PAPER)
    problem = DesignProblem(
        cfg, criterion=StringCriterion.PAPER, bounds=_bounds(h=(0.3, 0.5)), resolution=7
    )
    return design(problem)


def test_paper_design_meets_its_verdicts_in_an_independent_analyze(
    paper_design: DesignResult,
) -> None:
    assert paper_design.feasible, paper_design.reason
    rep = analyze(paper_design.config)
    assert rep.internally_stable
    assert verdict(rep, StringCriterion.PAPER).holds
    # Vehicle 1 (r_1 = 1) included: ||H_1||∞ <= 1 is its ||P_1/P_0||∞ <= 1.
    assert rep.vehicles[0].position_ratio.holds
    # Shorter than the paper's own h = 0.78 s, whose vehicle 1 fails (1.0796).
    assert paper_design.design.point.h < 0.78
    assert verdict(analyze(load_config(PAPER)), StringCriterion.PAPER).holds is False


@pytest.mark.parametrize(("tau", "delay"), [(0.5, 0.05)])
def test_pf_with_ka_zero_approaches_xiao_darbha_gao(tau: float, delay: float) -> None:
    # Xiao, Darbha and Gao (2008): with ka = 0 and r = 1 (PF) string stability needs
    # h >= 2 (tau + Δ), and the bound is approached as kp -> 0. Lower side: exact up to the
    # bisection tolerance. Upper side: the excess is of first order in the smallest kp
    # allowed, so it must shrink when kp's lower bound does.
    bound = 2 * (tau + delay)
    cfg = make_config(n=3, topology="pf", tau=tau, delay=delay, ka=0.0)
    excess = []
    for kp_lo in (0.01, 0.04):
        problem = DesignProblem(
            cfg,
            criterion=StringCriterion.POSITION,
            bounds=_bounds(ka=(0.0, 0.0), kp=(kp_lo, 2.0), h=(0.8, 2.0)),
            resolution=6,
        )
        res = design(problem)
        assert res.feasible, res.reason
        h = res.design.point.h
        assert h >= bound - problem.h_tol
        excess.append(h - bound)
        assert analyze(res.config).vehicles[0].position_ratio.holds
    assert excess[0] < excess[1]
    assert excess[0] < 0.03  # 1.1 s -> at most 1.13 s with kp >= 0.01


def test_a_headway_bounded_far_too_small_is_infeasible() -> None:
    cfg = load_config(PAPER)
    problem = DesignProblem(
        cfg, criterion=StringCriterion.PAPER, bounds=_bounds(h=(0.05, 0.1)), resolution=5
    )
    res = design(problem)
    assert not res.feasible
    assert "closest point" in res.reason
    assert res.design.slack < 0
    assert res.verifications == ()


def test_position_on_tpf_is_infeasible_and_names_vehicle_2() -> None:
    # On TPF the second follower listens to the leader directly: ||P_2/P_1||∞ > 1 for every
    # gain set we searched (README, "Design"), so `all` has no shared-gain design.
    cfg = load_config(PAPER)
    problem = DesignProblem(
        cfg, criterion=StringCriterion.POSITION, bounds=_bounds(h=(0.7, 1.5)), resolution=5
    )
    res = design(problem)
    assert not res.feasible
    assert "P2/P1" in res.reason


@pytest.fixture(scope="module")
def robust_design() -> DesignResult:
    cfg = load_config(PAPER)
    problem = DesignProblem(
        cfg,
        criterion=StringCriterion.PAPER,
        bounds=_bounds(h=(1.0, 1.0)),
        robust=(Range("tau", 0.8, 1.0), Range("delay", 0.0, 0.1)),
        resolution=6,
    )
    return design(problem)


@settings(
    max_examples=4, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(tau=st.floats(0.8, 1.0), delay=st.floats(0.0, 0.1))
def test_robust_design_holds_inside_the_ranges(
    robust_design: DesignResult, tau: float, delay: float
) -> None:
    assert robust_design.feasible, robust_design.reason
    cfg = designed_config(robust_design.problem.config, robust_design.design.point)
    rep = analyze(cfg.replace({"vehicle.tau": tau, "comms.delay": delay}))
    assert rep.internally_stable
    assert verdict(rep, StringCriterion.PAPER).holds


@pytest.mark.slow
def test_per_vehicle_gains_meet_all_on_the_paper_platoon() -> None:
    # Shared gains cannot meet `all` on TPF (||P_2/P_1||∞ > 1, test above); one gain set per
    # follower can: every vehicle, vehicle 1 included, under the independent analyze.
    cfg = load_config(PAPER)
    problem = DesignProblem(
        cfg,
        criterion=StringCriterion.ALL,
        bounds=_bounds(h=(4.5, 4.5)),
        resolution=6,
        gains=GainMode.PER_VEHICLE,
    )
    res = design(problem)
    assert res.feasible, res.reason
    assert len(res.design.point.vehicles) == cfg.n - 1
    rep = analyze(res.config, StringCriterion.ALL)
    assert rep.internally_stable
    assert rep.chosen.holds
    assert all(v.position_ratio.holds for v in rep.vehicles)
