"""Property-based cross-validation: on any drawn scenario (2-8 vehicles, τ 0.2-1.5 s,
headway, gains, delay 0-0.3 s in steps of dt, from rest or cruising, a step, ramp, sine,
half-sine or brake-to-stop leader), our ploeg/acc agree with Plexe's within the law
tolerance and the native engine with the co-simulation within the plant tolerance
(derived in :mod:`platoonlab.sumo.crossval`). A few examples per run, kept in
Hypothesis' database; ``platoonlab crossval --random N`` runs hundreds."""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from platoonlab.sumo.crossval import cross_validate
from platoonlab.sumo.scenarios import (
    ACC_LAMBDA,
    ACCEL,
    DELAY_STEPS,
    HEADWAY,
    KINDS,
    PLOEG_KD,
    PLOEG_KP,
    PROFILES,
    SPEED,
    START,
    TAU,
    VEHICLES,
    Scenario,
)


def _in(lo_hi: tuple[float, float]) -> st.SearchStrategy[float]:
    return st.floats(*lo_hi, allow_nan=False).map(lambda x: round(x, 3))


@st.composite
def scenarios(draw: st.DrawFn) -> Scenario:
    kind = draw(st.sampled_from(KINDS))
    at_rest = draw(st.booleans())
    profile = draw(st.sampled_from(PROFILES))
    accel = draw(_in(ACCEL))
    if not at_rest and profile != "brake" and draw(st.booleans()):
        accel = -accel  # from rest the leader only speeds up first
    return Scenario(
        kind=kind,
        vehicles=draw(st.integers(*VEHICLES)),
        tau=draw(_in(TAU)),
        headway=draw(_in(HEADWAY)),
        gain_a=draw(_in(PLOEG_KP if kind == "ploeg" else ACC_LAMBDA)),
        gain_b=draw(_in(PLOEG_KD)),
        delay_steps=draw(st.integers(*DELAY_STEPS)),
        speed=0.0 if at_rest else draw(_in(SPEED)),
        profile=profile,
        accel=accel,
        start=draw(_in(START)),
        duration=15.0,
    )


@pytest.mark.slow
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenarios())
def test_ours_agrees_with_plexe_and_the_native_engine(scenario: Scenario) -> None:
    assume(scenario.stable())
    result = cross_validate(scenario.config())
    assert result.law is not None
    assert result.law.ok, f"{scenario}\n{result.law}"
    assert result.plant.ok, f"{scenario}\n{result.plant}"
