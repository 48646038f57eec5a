"""Exact delay margin of the scalar loop against Routh, Padé and Theorem 1's bound."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pade_reference import pade_loop_roots, pade_margin

from platoonlab.analysis.conditions import sufficient_delay, theorem1
from platoonlab.analysis.margins import loop_stability, rhp_roots_delay_free
from platoonlab.analysis.params import LoopParams

PAPER = {"tau": 0.9, "kp": 0.1, "kv": 0.61, "ka": 0.41, "h": 0.78}

loops = st.fixed_dictionaries(
    {
        "tau": st.floats(0.1, 2.0),
        "kp": st.floats(0.05, 2.0),
        "kv": st.floats(0.0, 2.0),
        "ka": st.floats(0.0, 1.5),
        "h": st.floats(0.0, 2.0),
        "r": st.integers(1, 4),
    }
)


@settings(max_examples=80, deadline=None)
@given(p=loops)
def test_rhp_count_at_zero_delay_agrees_with_routh_hurwitz(p: dict[str, float]) -> None:
    # Routh-Hurwitz for a3 s^3 + a2 s^2 + a1 s + a0 (all a_k > 0): stable iff a2 a1 > a3 a0.
    a3, a2 = p["tau"], 1 + p["r"] * p["ka"]
    a1, a0 = p["r"] * (p["kv"] + p["kp"] * p["h"]), p["r"] * p["kp"]
    assume(abs(a2 * a1 - a3 * a0) > 1e-6 * max(1.0, a3 * a0))
    stable = a1 > 0 and a2 * a1 > a3 * a0
    assert (rhp_roots_delay_free(**p) == 0) == stable


def test_paper_delay_margins() -> None:
    # Exact margins of the paper's loop (table two_pf_parameters) against Padé(10)
    # (bisection on the rightmost root of the rational approximation).
    for r in (1, 2):
        exact = float(loop_stability(delay=0.05, r=r, **PAPER).delay_margin)
        assert exact == pytest.approx(pade_margin(10, 3.0, r=r, **PAPER), rel=1e-6)
    # Theorem 1's bound 1/(r (kv + kp h)) = 0.7267 s is sufficient only: the exact margin
    # for r = 2 is larger.
    bound = sufficient_delay(LoopParams(delay=0.05, r=2, **PAPER))
    margin = float(loop_stability(delay=0.05, r=2, **PAPER).delay_margin)
    assert bound == pytest.approx(0.72674, abs=1e-5)
    assert margin > bound


def test_pade_margin_converges_to_the_exact_margin() -> None:
    # Padé of growing order: the margin error falls monotonically to the exact value.
    loop = {**PAPER, "r": 2}
    exact = float(loop_stability(delay=0.0, **loop).delay_margin)
    errors = [abs(pade_margin(n, 3.0, **loop) - exact) for n in (1, 2, 3, 5)]
    assert all(b < a for a, b in itertools.pairwise(errors))
    assert errors[-1] < 1e-6 * exact
    assert errors[0] > 1e-4  # order 1 is visibly off: the comparison can fail


@settings(max_examples=60, deadline=None)
@given(p=loops, frac=st.floats(0.0, 3.0))
def test_verdict_agrees_with_the_rightmost_pade_8_root(p: dict[str, float], frac: float) -> None:
    # Second method: the rightmost root of the Padé(8) characteristic polynomial. Points
    # where it sits on the axis (within 1e-6) are ambiguous and skipped.
    at0 = loop_stability(delay=0.0, **p)
    margin = float(at0.delay_margin)
    delay = frac * (margin if np.isfinite(margin) and margin > 0 else 1.0)
    delay = min(delay, 1.5)  # Padé(8) is exact to ~1e-9 in the relevant band for these Δ
    if delay < 1e-3:  # Padé of a tiny Δ is numerically degenerate (coefficients ~ Δ^8)
        delay = 0.0
    rightmost = pade_loop_roots(8, delay, **p).real.max()
    assume(abs(rightmost) > 1e-6)
    # Padé(8) can be off for a long Δ on a slow loop (tau = 0.11, kp = 0.055, kv = ka = 0,
    # Δ = 1.5 s: a spurious root at Re s = +0.038 while the exact margin is 26.9 s): a
    # reference verdict counts only where Padé(16) has converged to the same sign.
    assume((pade_loop_roots(16, delay, **p).real.max() < 0) == (rightmost < 0))
    assert bool(loop_stability(delay=delay, **p).stable) == (rightmost < 0)


def test_theorem_1_delay_bound_is_not_always_below_the_exact_margin() -> None:
    # A counterexample found by random search (in ~16% of 2e5 random loops whose gains
    # satisfy Theorem 1 strictly, the exact margin is below the bound): tau = 0.1,
    # kp = 0.15, kv = 0.01, ka = 1.9, h = 0.5, r = 1 satisfies the four conditions of
    # eq. internal_stability_conditions strictly; eq. internal_stability_specification
    # promises stability for Δ < 1/(kv + kp h) = 11.76 s, but the exact margin is
    # 0.1314 s (a pair crosses at ω = 16.15 rad/s), confirmed by Padé(10), and Padé(12) has
    # a root at Re s = +0.89 for Δ = 0.5 s. The printed Theorem 1 is not sufficient here;
    # the report shows the exact margin next to the bound and says so.
    loop = {"tau": 0.1, "kp": 0.15, "kv": 0.01, "ka": 1.9, "h": 0.5, "r": 1}
    lp = LoopParams(delay=0.5, **loop)  # type: ignore[arg-type]
    assert all(c.holds and c.value > 0.05 for c in theorem1(lp))
    assert sufficient_delay(lp) == pytest.approx(1 / 0.085)
    exact = float(loop_stability(delay=0.5, **loop).delay_margin)
    assert exact == pytest.approx(pade_margin(10, 3.0, **loop), rel=1e-6)
    assert exact == pytest.approx(0.13143, abs=1e-5)
    assert pade_loop_roots(12, 0.5, **loop).real.max() > 0.5
    assert not bool(loop_stability(delay=0.5, **loop).stable)


def test_vectorised_over_headway_and_delay() -> None:
    h = np.linspace(0.2, 2.0, 9)[:, None]
    delay = np.linspace(0.0, 2.0, 11)[None, :]
    grid = loop_stability(tau=0.9, kp=0.1, kv=0.61, ka=0.41, h=h, delay=delay, r=2)
    assert grid.stable.shape == (9, 11)
    one = loop_stability(tau=0.9, kp=0.1, kv=0.61, ka=0.41, h=h[4, 0], delay=delay[0, 7], r=2)
    assert bool(grid.stable[4, 7]) == bool(one.stable)
    assert grid.delay_margin[4, 7] == pytest.approx(float(one.delay_margin))
    # The margin does not depend on the configured Δ; the verdict is Δ < margin here.
    np.testing.assert_array_equal(grid.stable, delay < grid.delay_margin)


def test_unstable_at_zero_delay_has_margin_zero() -> None:
    # kv = h = 0: tau s^3 + (1 + r ka) s^2 + r kp has a2 a1 = 0 < a3 a0 (Routh): unstable.
    st0 = loop_stability(tau=0.5, kp=1.0, kv=0.0, ka=0.2, h=0.0, delay=0.1, r=1)
    assert int(st0.rhp_at_zero) == 2
    assert float(st0.delay_margin) == 0.0
    assert not bool(st0.stable)


def test_own_states_undelayed_make_the_scalar_loop_delay_free() -> None:
    # delay_own_state = false: tau s^3 + s^2 + r (ka s^2 + (kv + kp h) s + kp), no delay.
    st1 = loop_stability(delay=5.0, r=2, delay_own_state=False, **PAPER)
    assert bool(st1.stable)
    assert np.isinf(st1.delay_margin)
