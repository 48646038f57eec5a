"""The agents' state machines driven by synthetic observations (no simulator).

An ideal world: the leader drives at a constant speed and every other vehicle is exactly
where its own beliefs (``w, e``) put it behind the nearest present slot ahead, so every
gap is settled the moment its ramp ends; messages arrive after Δ at the next 10 Hz tick.
The sequences must be the protocol's (:mod:`platoonlab.maneuver.agent`), the ramps bounded
by ``rate``, the links switched on the phases' neighbour sets.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from mcases import maneuver_config

from platoonlab.maneuver.agent import DETECT_TICKS, HOLD, Observation, VehicleAgent
from platoonlab.maneuver.plan import RANGE_MAX, ManeuverPlan, build_plan
from platoonlab.maneuver.protocol import ALL, Code, ManeuverMessage

TICK = 0.1  # [s] the controller period
SPEED = 10.0  # [m/s]


class IdealWorld:
    """Agents in a world that tracks every desired gap exactly."""

    def __init__(self, plan: ManeuverPlan, intruder: tuple[float, float, float] | None = None):
        self.plan = plan
        self.agents = [VehicleAgent(plan, i) for i in range(plan.n)]
        self.p = np.array(plan.p_init)
        self.queue: list[ManeuverMessage] = []
        self.log: list[ManeuverMessage] = []
        self.intruder = intruder  # (follower, enter, leave) [s]: the range drops meanwhile
        self.trace: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.behind = {m.vehicle: m.behind for m in plan.maneuvers if m.kind == "join"}

    def place(self, t: float) -> None:
        plan = self.plan
        self.p[0] = plan.p_init[0] + SPEED * t
        for i in range(1, plan.n):
            ag = self.agents[i]
            if ag.phase == "left":
                self.p[i] += 0.0  # keeps its place beside the platoon (irrelevant here)
                continue
            ahead = max(j for j in ag.present if j < i)
            desired = sum(
                ag.weights[k] * (plan.headway[k] * SPEED + plan.standstill[k]) + ag.extra[k]
                for k in range(ahead + 1, i + 1)
            ) + sum(ag.weights[k] * plan.length[k] for k in range(ahead, i))
            if ag.phase in ("waiting", "requested"):  # a joiner keeps its start offset
                desired += self.behind.get(i, 0.0) - ag.extra[i]
            self.p[i] = self.p[ahead] - desired

    def run(self, until: float) -> None:
        for step in range(round(until / TICK) + 1):
            t = step * TICK
            self.place(t)
            delivered = [m for m in self.queue if m.t + self.plan.delay <= t + 1e-9]
            self.queue = [m for m in self.queue if m not in delivered]
            for i, ag in enumerate(self.agents):
                held = {j: float(self.p[j]) for j in range(self.plan.n) if j != i}
                gap = RANGE_MAX
                ahead = [j for j in ag.present if j < i]
                if ahead:
                    j = max(ahead)
                    gap = float(self.p[j] - self.plan.length[j] - self.p[i])
                cut = self.intruder
                if cut is not None and cut[0] == i and cut[1] <= t < cut[2]:
                    gap = 3.0
                obs = Observation(t, float(self.p[i]), SPEED, gap, held)
                sent = ag.tick(obs, [m for m in delivered if m.to(i)])
                self.queue += sent
                self.log += sent
            self.trace.append(
                (
                    t,
                    np.array([a.weights for a in self.agents]),
                    np.array([a.extra for a in self.agents]),
                )
            )

    def codes(self) -> list[tuple[Code, int, int]]:
        return [(m.code, m.sender, m.receiver) for m in self.log]


def world(maneuver: dict[str, Any], vehicles: int = 4, **kw: Any) -> IdealWorld:
    plan = build_plan(maneuver_config([maneuver], vehicles=vehicles, speed=SPEED))
    return IdealWorld(plan, **kw)


def test_a_tail_join_follows_the_protocol() -> None:
    w = world({"kind": "join", "vehicle": 3, "start": 2.0, "rate": 1.0, "behind": 5.0})
    assert not w.agents[3].listens.any() or w.agents[3].listens[2]
    w.run(40.0)
    assert w.codes() == [
        (Code.JOIN_REQUEST, 3, 0),
        (Code.JOIN_ACCEPT, 0, ALL),
        (Code.IN_POSITION, 3, 0),
        (Code.MERGE, 0, ALL),
        (Code.MERGED, 3, ALL),
        (Code.DONE, 0, ALL),
    ]
    t = {m.code: m.t for m in w.log}
    # the joiner closes 5 m at 1 m/s, then holds HOLD before IN_POSITION
    assert t[Code.IN_POSITION] - t[Code.JOIN_ACCEPT] == pytest.approx(5.0 + HOLD + TICK, abs=0.25)
    assert t[Code.MERGED] - t[Code.MERGE] == pytest.approx(2.0 + w.plan.delay, abs=TICK + 1e-9)
    joiner = w.agents[3]
    assert joiner.lane == 0
    assert joiner.phase == "platoon"
    # TPF after the join: 3 hears 2 and 1
    assert list(np.flatnonzero(joiner.listens)) == [1, 2]


def test_a_middle_join_opens_the_gap_at_the_rate_before_the_merge() -> None:
    rate = 0.8
    w = world({"kind": "join", "vehicle": 2, "start": 1.0, "rate": rate, "behind": 4.0}, vehicles=5)
    # before: 3 hears 1 and 0 (its two predecessors in the platoon without 2), the joiner
    # its predecessors of the "after" sets
    assert list(np.flatnonzero(w.agents[3].listens)) == [0, 1]
    assert list(np.flatnonzero(w.agents[2].listens)) == [0, 1]
    w.run(60.0)
    codes = [c for c, _, _ in w.codes()]
    assert codes[:2] == [Code.JOIN_REQUEST, Code.JOIN_ACCEPT]
    assert set(codes[2:4]) == {Code.GAP_OPEN, Code.IN_POSITION}
    assert codes[4:] == [Code.MERGE, Code.MERGED, Code.DONE]
    assert (Code.GAP_OPEN, 3, 0) in w.codes()
    # the desired gap of 3 behind 1 grows by at most rate per second
    span = w.plan.headway[2] * SPEED + w.plan.standstill[2] + w.plan.length[2]
    ws = np.array([tr[1][3, 2] for tr in w.trace])
    assert np.max(np.diff(ws)) * span / TICK <= rate * (1 + 1e-9)
    assert ws[-1] == 1.0
    assert list(np.flatnonzero(w.agents[3].listens)) == [1, 2]
    assert list(np.flatnonzero(w.agents[4].listens)) == [2, 3]


def test_a_leave_drops_the_links_and_closes_the_gap() -> None:
    w = world({"kind": "leave", "vehicle": 2, "start": 1.0, "rate": 1.0}, vehicles=5)
    assert list(np.flatnonzero(w.agents[3].listens)) == [1, 2]
    w.run(40.0)
    assert w.codes() == [
        (Code.LEAVE_REQUEST, 2, 0),
        (Code.LEAVE_ACCEPT, 0, ALL),
        (Code.LEFT, 2, ALL),
        (Code.GAP_CLOSED, 3, 0),
        (Code.DONE, 0, ALL),
    ]
    leaver = w.agents[2]
    assert leaver.lane == 1
    assert leaver.override == 0.0
    assert not leaver.listens.any()
    assert list(np.flatnonzero(w.agents[3].listens)) == [0, 1]
    assert list(np.flatnonzero(w.agents[4].listens)) == [1, 3]
    assert w.agents[3].weights[2] == 0.0


def test_a_tail_leave_is_done_when_it_has_left() -> None:
    w = world({"kind": "leave", "vehicle": 3, "start": 1.0})
    w.run(10.0)
    assert [c for c, _, _ in w.codes()] == [
        Code.LEAVE_REQUEST,
        Code.LEAVE_ACCEPT,
        Code.LEFT,
        Code.DONE,
    ]


@pytest.mark.parametrize("stay", [5.0, None])
def test_a_cut_in_is_detected_on_two_ticks_and_the_gap_opens(stay: float | None) -> None:
    man: dict[str, Any] = {"kind": "cut_in", "vehicle": 2, "start": 1.0, "rate": 2.0}
    leave = math.inf
    if stay is not None:
        man["stay"] = stay
        leave = 25.0
    w = world(man, intruder=(2, 3.0, leave))
    w.run(50.0)
    codes = [c for c, _, _ in w.codes()]
    detected = next(m for m in w.log if m.code == Code.CUT_IN_DETECTED)
    assert detected.t == pytest.approx(3.0 + (DETECT_TICKS - 1) * TICK)
    assert detected.value == 3.0
    room = 4.5 + w.plan.standstill[2] + w.plan.headway[2] * SPEED
    e = np.array([tr[2][2, 2] for tr in w.trace])
    assert np.max(np.abs(np.diff(e))) <= 2.0 * TICK + 1e-9
    if stay is None:
        assert codes == [Code.CUT_IN_DETECTED, Code.GAP_OPEN, Code.DONE]
        assert e[-1] == pytest.approx(room)
        assert not w.agents[2].trust_pred_accel
    else:
        assert codes == [
            Code.CUT_IN_DETECTED,
            Code.GAP_OPEN,
            Code.CUT_OUT_DETECTED,
            Code.GAP_CLOSED,
            Code.DONE,
        ]
        out = next(m for m in w.log if m.code == Code.CUT_OUT_DETECTED)
        assert out.t == pytest.approx(leave + HOLD, abs=TICK + 1e-9)
        assert e.max() == pytest.approx(room)
        assert e[-1] == 0.0
        assert w.agents[2].trust_pred_accel
    # every vehicle behind makes the same room in front of 2 (MPF r = 2: 3 hears 1)
    assert w.trace[-1][2][3, 2] == pytest.approx(e[-1])


def test_no_cut_in_is_seen_without_an_intruder() -> None:
    w = world({"kind": "cut_in", "vehicle": 2, "start": 1.0})
    w.run(20.0)
    assert w.log == []
