"""Random maneuvers complete without collision (Hypothesis).

Kind (join, leave, cut-in), slot, start, rate and topology (PF, TPF, BD, PLF) drawn at
random on the paper's platoon of 4 or 5 vehicles cruising; the cut-ins with the safety
supervisor on (a 4.5 m car into the gap at 20 m/s, which it changes out of after 5 s).
Every run must end with the leader's DONE and no collision in any lane.
"""

from __future__ import annotations

from typing import Any

import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from mcases import maneuver_config

from platoonlab.sim import simulate

TOPOLOGIES: dict[str, dict[str, Any]] = {
    "pf": {"platoon.topology": "pf", "platoon.predecessors": None},
    "tpf": {"platoon.topology": "mpf", "platoon.predecessors": 2},
    "bd": {"platoon.topology": "bd", "platoon.predecessors": None},
    "plf": {"platoon.topology": "plf", "platoon.predecessors": None},
}


@st.composite
def scenarios(draw: st.DrawFn) -> tuple[dict[str, Any], dict[str, Any], int, float]:
    vehicles = draw(st.integers(4, 5))
    kind = draw(st.sampled_from(["join", "leave", "cut_in"]))
    man: dict[str, Any] = {
        "kind": kind,
        "vehicle": draw(st.integers(1, vehicles - 1)),
        "start": draw(st.floats(1.0, 5.0)),
        "rate": draw(st.floats(0.5, 2.0)),
    }
    topology = draw(st.sampled_from(sorted(TOPOLOGIES)))
    event(f"{kind} on {topology}")
    updates = dict(TOPOLOGIES[topology])
    speed = 10.0
    if kind == "join":
        man["behind"] = draw(st.floats(3.0, 12.0))
        updates["sim.duration"] = 90.0
    elif kind == "leave":
        updates["sim.duration"] = 70.0
    else:
        man["stay"] = 5.0
        speed = 20.0
        updates |= {"vehicle.length": 4.5, "safety.enabled": True, "sim.duration": 90.0}
    return man, updates, vehicles, speed


@pytest.mark.slow
@settings(
    max_examples=8, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow]
)
@given(scenarios())
def test_random_maneuvers_complete_without_collision(
    case: tuple[dict[str, Any], dict[str, Any], int, float],
) -> None:
    man, updates, vehicles, speed = case
    cfg = maneuver_config(
        [man], updates | {"sim.stop_on_collision": False}, vehicles=vehicles, speed=speed
    )
    r = simulate(cfg)
    codes = [ev["code"] for ev in r.maneuver_events]
    assert "done" in codes, (man, updates, codes)
    assert r.collisions == [], (man, updates, r.collisions[:2])
