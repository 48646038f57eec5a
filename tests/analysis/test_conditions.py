"""Theorem 1/2 and h_min against the paper's stated values and Xiao, Darbha and Gao."""

from __future__ import annotations

import math

import pytest

from platoonlab.analysis.conditions import all_conditions, delay_bound, h_min, theorem1, theorem2
from platoonlab.analysis.params import LoopParams

# Table two_pf_parameters (ka = 0.41 in the table; the text's 0.4 does not give 0.719).
PAPER = LoopParams(tau=0.9, kp=0.1, kv=0.61, ka=0.41, h=0.78, delay=0.05, r=2)


def test_paper_h_min_is_0_719() -> None:
    # Section "Results": "The minimum time headway for these parameters is h_min = 0.719";
    # eq. hmin_criteria: 2 (0.9 + 0.05) / (2 * 2 * 0.41 + 1) = 0.71970.
    value = h_min(0.9, 0.41, 0.05, 2)
    assert value == pytest.approx(0.7197, abs=5e-5)
    assert math.floor(value * 1000) / 1000 == 0.719  # the paper truncates to 3 digits
    # With the text's ka = 0.4 it would be 0.7308, not the paper's 0.719.
    assert h_min(0.9, 0.40, 0.05, 2) == pytest.approx(0.7308, abs=5e-5)


@pytest.mark.parametrize(("tau", "delay"), [(0.5, 0.1), (0.9, 0.05), (0.2, 0.3)])
def test_h_min_with_ka_zero_is_xiao_darbha_gao(tau: float, delay: float) -> None:
    # Xiao, Darbha and Gao (2008, 2011): predecessor following with a delay and no
    # acceleration feedback needs h >= 2 (tau + Δ).
    assert h_min(tau, 0.0, delay, 1) == pytest.approx(2 * (tau + delay))


def test_paper_table_meets_theorem_1_2_and_the_delay_bound_for_r_2() -> None:
    # Section "Results": with the table's parameters and r = 2 "both the internal stability
    # specification and the string stability criteria are met" and h = 0.78 > h_min.
    failing = [c.name for c in all_conditions(PAPER) if not c.holds]
    assert failing == []


def test_theorem_2_condition_6_fails_for_the_first_follower() -> None:
    # Vehicle 1 listens to r_1 = 1 vehicle; condition 6 with r = l = 1:
    # kp^2 h^2 + 2 kp kv h - 2 kp = 0.006084 + 0.095160 - 0.2 = -0.098756 < 0.
    cond = {c.name: c for c in theorem2(LoopParams(0.9, 0.1, 0.61, 0.41, 0.78, 0.05, 1))}
    assert cond["theorem2.6[l=1]"].value == pytest.approx(-0.098756)
    assert not cond["theorem2.6[l=1]"].holds


def test_theorem_1_fourth_condition_reads_kv_plus_kp_h_at_least_kp_tau() -> None:
    # The paper prints "k_v + k_p h ) >= k_p tau" (a stray parenthesis).
    p = LoopParams(tau=2.0, kp=1.0, kv=0.5, ka=0.3, h=1.0, delay=0.0, r=1)
    fourth = theorem1(p)[3]
    assert fourth.value == pytest.approx(0.5 + 1.0 - 2.0)
    assert not fourth.holds
    assert theorem1(p.__class__(2.0, 1.0, 1.5, 0.3, 1.0, 0.0, 1))[3].holds


def test_delay_bound_value() -> None:
    # eq. internal_stability_specification: Δ r (kv + kp h) = 0.05 * 2 * 0.688 = 0.0688.
    assert delay_bound(PAPER).value == pytest.approx(0.0688)
    assert delay_bound(PAPER).holds


def test_condition_6_is_listed_for_every_l() -> None:
    names = [c.name for c in theorem2(LoopParams(0.9, 0.1, 0.61, 0.41, 0.78, 0.05, 3))]
    assert names[-3:] == ["theorem2.6[l=1]", "theorem2.6[l=2]", "theorem2.6[l=3]"]
