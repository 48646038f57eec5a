"""Beacon plausibility: non-finite, absurd, future and jumping states are refused."""

from __future__ import annotations

import math

import pytest

from platoonlab.runtime.validate import JUMP_HORIZON, MAX_ACCEL, Bounds, State, StateCheck

B = Bounds(v_min=-1.0, v_max=31.0, a_max=MAX_ACCEL + 2.0, future=2.0)
GOOD = State(t=10.0, p=50.0, v=5.0, a=0.2, u=0.1, gap=math.nan)


def test_a_plausible_state_passes_and_becomes_the_reference() -> None:
    check = StateCheck(B)
    assert check(GOOD, now=10.05)
    assert check.last == GOOD
    assert check(State(10.1, 50.5, 5.02, 0.2, 0.1), now=10.15)


@pytest.mark.parametrize(
    ("state", "why"),
    [
        (State(math.nan, 50.0, 5.0, 0.0, 0.0), "non-finite"),
        (State(10.0, math.nan, 5.0, 0.0, 0.0), "non-finite"),
        (State(10.0, 50.0, math.inf, 0.0, 0.0), "non-finite"),
        (State(10.0, 50.0, 5.0, 0.0, 0.0, math.inf), "non-finite"),
        (State(10.0, 1e308, 5.0, 0.0, 0.0), "position"),
        (State(10.0, 50.0, 1e308, 0.0, 0.0), "speed"),
        (State(10.0, 50.0, -5.0, 0.0, 0.0), "speed"),  # reversing, not allowed
        (State(10.0, 50.0, 5.0, 1e308, 0.0), "acceleration"),
        (State(10.0, 50.0, 5.0, 0.0, -40.0), "acceleration"),
        (State(1e308, 50.0, 5.0, 0.0, 0.0), "time"),
        (State(13.0, 50.0, 5.0, 0.0, 0.0), "time"),  # 3 s in the future
        (State(-1.0, 50.0, 5.0, 0.0, 0.0), "time"),
    ],
)
def test_implausible_states_are_refused_with_the_reason(state: State, why: str) -> None:
    check = StateCheck(B)
    assert not check(state, now=10.0)
    assert why in check.reason
    assert (check.refused, check.accepted, check.last) == (1, 0, None)


def test_jumps_against_the_last_state_are_refused_and_the_reference_ages_out() -> None:
    check = StateCheck(B)
    assert check(GOOD, now=10.0)
    assert not check(State(10.1, 90.0, 5.0, 0.2, 0.1), now=10.1)  # 40 m in 0.1 s
    assert "position jump" in check.reason
    assert not check(State(10.1, 50.5, 25.0, 0.2, 0.1), now=10.1)  # 20 m/s in 0.1 s
    assert "speed jump" in check.reason
    # A sender that really moved on (a reset) is taken again once the reference is old.
    later = 10.0 + JUMP_HORIZON + 0.1
    assert check(State(later, 900.0, 5.0, 0.0, 0.0), now=later)
