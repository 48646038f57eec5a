"""``[[maneuvers]]`` validation and the plan built from it (phases, union, initial state)."""

from __future__ import annotations

from typing import Any

import pytest
from mcases import maneuver_config

from platoonlab.errors import ConfigError
from platoonlab.maneuver.phases import sub_config
from platoonlab.maneuver.plan import build_plan

JOIN = {"kind": "join", "vehicle": 2, "start": 1.0}
BAD: list[tuple[list[dict[str, Any]], dict[str, Any], str]] = [
    ([JOIN | {"vehicle": 4}], {}, "maneuvers[0].vehicle: must be a follower slot (1..3), got 4"),
    ([JOIN | {"kind": "leave", "vehicle": 0}], {}, "maneuvers[0].vehicle: must be >= 1, got 0"),
    ([JOIN | {"start": 60.0}], {}, "maneuvers[0].start: must be < sim.duration (60 s), got 60"),
    (
        [JOIN | {"kind": "leave", "behind": 3.0}],
        {},
        "maneuvers[0].behind: only a join maneuver takes it, not a leave",
    ),
    ([JOIN | {"stay": 3.0}], {}, "maneuvers[0].stay: only a cut_in maneuver takes it"),
    (
        [JOIN, JOIN | {"kind": "leave", "start": 30.0}],
        {},
        "maneuvers[1].vehicle: slot 2 already has maneuvers[0]",
    ),
    ([JOIN | {"rate": 0.0}], {}, "maneuvers[0].rate: must be > 0"),
    ([JOIN | {"kind": "merge"}], {}, "maneuvers[0].kind:"),
    ([JOIN | {"speed": 1.0}], {}, "maneuvers[0].speed: unknown key"),
    (
        [JOIN | {"kind": "cut_in"}],
        {"gap_check.enabled": True},
        "maneuvers: not with [gap_check] on",
    ),
]


@pytest.mark.parametrize(("maneuvers", "updates", "message"), BAD)
def test_bad_maneuvers_are_one_line_errors(
    maneuvers: list[dict[str, Any]], updates: dict[str, Any], message: str
) -> None:
    with pytest.raises(ConfigError) as err:
        maneuver_config(maneuvers, updates)
    text = str(err.value)
    assert message in text
    assert "\n" not in text


def test_an_explicit_topology_that_strands_a_follower_is_refused() -> None:
    cfg = maneuver_config(
        [{"kind": "leave", "vehicle": 1, "start": 1.0}],
        {"platoon.topology": None, "platoon.predecessors": None,
         "platoon.neighbors": {"1": [0], "2": [1], "3": [2, 1]}},
    )  # fmt: skip
    with pytest.raises(ConfigError, match=r"phase maneuvers\[0\] \(leave 1\): slot 2 has no"):
        build_plan(cfg)


def test_a_middle_join_plan() -> None:
    cfg = maneuver_config([{"kind": "join", "vehicle": 2, "start": 5.0, "behind": 8.0}], vehicles=5)
    plan = build_plan(cfg)
    assert [ph.present for ph in plan.phases] == [(0, 1, 3, 4), (0, 1, 2, 3, 4)]
    # TPF on 4 vehicles mapped to slots, then on 5
    assert plan.phases[0].neighbors == ((), (0,), (), (1, 0), (3, 1))
    assert plan.phases[1].neighbors == ((), (0,), (1, 0), (2, 1), (3, 2))
    assert plan.union.neighbors == ((), (0,), (0, 1), (0, 1, 2), (1, 2, 3))
    assert plan.lanes0 == (0, 0, 1, 0, 0)
    # closed over the absent slot 2; the joiner 8 m behind its slot
    h, d, v = 0.78, 0.6, 10.0
    gap = h * v + d
    assert plan.p_init[1] == pytest.approx(-gap)
    assert plan.p_init[3] == pytest.approx(-2 * gap)
    assert plan.p_init[2] == pytest.approx(-2 * gap - 8.0)
    assert plan.v_init == (v,) * 5


def test_mpf_r_is_capped_in_a_small_phase() -> None:
    cfg = maneuver_config(
        [{"kind": "join", "vehicle": 2, "start": 5.0}],
        {"platoon.topology": "mpf", "platoon.predecessors": 2},
        vehicles=3,
    )
    plan = build_plan(cfg)
    assert plan.phases[0].neighbors == ((), (0,), ())
    assert plan.phases[1].neighbors == ((), (0,), (1, 0))


def test_a_cut_in_needs_the_follower_to_hear_its_predecessor() -> None:
    cfg = maneuver_config(
        [{"kind": "cut_in", "vehicle": 2, "start": 5.0}],
        {"platoon.topology": None, "platoon.predecessors": None,
         "platoon.neighbors": {"1": [0], "2": [0], "3": [2]}},
    )  # fmt: skip
    with pytest.raises(ConfigError, match=r"maneuvers\[0\].vehicle: slot 2 does not hear slot 1"):
        build_plan(cfg)


def test_a_phase_sub_config_keeps_each_vehicles_parameters_and_links() -> None:
    cfg = maneuver_config(
        [{"kind": "leave", "vehicle": 2, "start": 5.0}],
        {
            "vehicles": [{"index": 3, "tau": 0.5}, {"index": 2, "tau": 0.7}],
            "comms.links": [
                {"from": 1, "to": 3, "delay": 0.08},
                {"from": 2, "to": 3, "delay": 0.2},
            ],
        },
        vehicles=5,
    )
    after = build_plan(cfg).phases[1]
    sub = sub_config(cfg, after)
    assert sub.n == 4
    assert sub.topology.neighbors == ((), (0,), (1, 0), (2, 1))
    assert [v.tau for v in sub.vehicles] == [0.9, 0.9, 0.5, 0.9]  # slot 3 is vehicle 2 now
    assert [(ln.sender, ln.receiver, ln.delay) for ln in sub.comms.links] == [(1, 2, 0.08)]
    assert sub.maneuvers == ()
