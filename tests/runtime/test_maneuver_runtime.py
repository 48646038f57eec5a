"""The platform's maneuver parts without processes: the Maneuver message and old bags, the
validation of received maneuver messages and their delivery after Δ, lane-aware range
sensing, the intruder's script, the traffic principal's keys, and the steering of the
supervisor (the pipeline's effective arrays)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
from mruntime_cases import CUT_IN, JOIN_MIDDLE, LEAVE_MIDDLE, config

from platoonlab.config.maneuvers import MANEUVER_KINDS
from platoonlab.gcs.platoon import PlatoonModel
from platoonlab.io import msgs
from platoonlab.maneuver.protocol import ALL, Code
from platoonlab.modes import VehicleMode
from platoonlab.runtime import keys
from platoonlab.runtime.adapter import Body, range_ahead
from platoonlab.runtime.auth import Keyring, Verdict
from platoonlab.runtime.bus import Received
from platoonlab.runtime.fusion import Estimate
from platoonlab.runtime.maneuver import ManeuverNode, kind_code, observation, problem
from platoonlab.runtime.supervisor import Beacon, Steering, Supervisor
from platoonlab.runtime.traffic import Intruding
from platoonlab.runtime.world import plan_of, topology_of, traffic_count

SECRET = b"s" * 32
PID = "mplatoon"


# ---------------------------------------------------------------------------- messages
def test_maneuver_codes_are_the_protocols_name_by_name() -> None:
    codes = msgs.constants("Maneuver", "CODE_")
    assert codes == {f"CODE_{c.name}": int(c) for c in Code}
    kinds = msgs.constants("Maneuver", "KIND_")
    assert sorted(kinds) == sorted(f"KIND_{k.upper()}" for k in MANEUVER_KINDS)
    assert len(set(kinds.values())) == len(kinds)


def _legacy_bytes(name: str, message: Any) -> bytes:
    # The message as a bag recorded before the appended fields existed.
    store = msgs.typestore()
    legacy = f"{msgs.LEGACY}/msg/{name}"
    cls = store.types[legacy]
    fields = {f: getattr(message, f) for f, _ in store.fielddefs[legacy][1]}
    return bytes(store.serialize_cdr(cls(**fields), legacy))


def _state(**extra: Any) -> Any:
    return msgs.make(
        "VehicleState", vehicle=1, seq=3, stamp_ns=5, t=1.5, p=2.0, v=3.0, a=0.1, u=0.2,
        gap=4.0, mode=2, **extra,
    )  # fmt: skip


def test_old_bags_decode_with_the_appended_fields_defaulted() -> None:
    state = _state(lane=1)
    old = msgs.decode(_legacy_bytes("VehicleState", state), "VehicleState")
    assert old.__msgtype__ == msgs.msgtype("VehicleState")
    assert (old.p, old.gap, old.mode, old.lane) == (2.0, 4.0, 2, 0)
    assert msgs.decode(msgs.encode(state), "VehicleState").lane == 1
    status = msgs.make(
        "VehicleStatus", vehicle=2, seq=1, stamp_ns=0, t=1.0, mode=2, alarm=0, alarm_text="",
        controller_ticks=10, controller_missed=0, lowlevel_ticks=50, lowlevel_missed=0,
        gains_accepted=0, gains_refused=0, senders=[], lane=1, phase="approach",
    )  # fmt: skip
    back = msgs.decode(_legacy_bytes("VehicleStatus", status), "VehicleStatus")
    assert (back.controller_ticks, back.lane, back.phase) == (10, 0, "")
    new = msgs.decode(msgs.encode(status), "VehicleStatus")
    assert (new.lane, new.phase) == (1, "approach")


def test_make_defaults_only_the_appended_fields() -> None:
    assert _state().lane == 0
    with pytest.raises(TypeError):
        msgs.make("VehicleState", vehicle=1)


# ---------------------------------------------------------------------------- validation
def _maneuver(**over: Any) -> Any:
    fields: dict[str, Any] = {
        "seq": 1, "stamp_ns": 0, "t": 2.0, "maneuver": 0, "kind": kind_code("join"),
        "code": int(Code.JOIN_REQUEST), "sender": 2, "receiver": 0, "value": math.nan,
    }  # fmt: skip
    fields.update(over)
    return msgs.make("Maneuver", **fields)


PLAN = plan_of(config([JOIN_MIDDLE, {**CUT_IN, "vehicle": 1}]))


@pytest.mark.parametrize(
    ("key_sender", "over", "reason"),
    [
        (2, {}, None),
        (3, {"sender": 3, "code": int(Code.GAP_OPEN)}, None),  # the rear reports the gap open
        (0, {"code": int(Code.JOIN_ACCEPT), "sender": 0, "receiver": ALL}, None),
        (
            1,
            {
                "maneuver": 1,
                "kind": kind_code("cut_in"),
                "sender": 1,
                "code": int(Code.CUT_IN_DETECTED),
                "value": 2.0,
                "receiver": ALL,
            },
            None,
        ),
        (3, {}, "sender"),  # vehicle 3 claims to be 2
        (None, {}, "sender"),  # not a platoon vehicle's key
        (1, {"sender": 1, "code": int(Code.JOIN_ACCEPT)}, "slot"),  # only the leader accepts
        (3, {"sender": 3}, "slot"),  # only the joiner asks
        (2, {"maneuver": 7}, "slot"),
        (2, {"kind": kind_code("leave")}, "slot"),
        (2, {"code": 99}, "slot"),
        (2, {"receiver": 9}, "slot"),
        (1, {"sender": 1, "code": int(Code.GAP_OPEN)}, "slot"),  # ahead of the joiner
        (2, {"value": math.inf}, "value"),
        (2, {"t": math.nan}, "value"),
        (
            1,
            {
                "maneuver": 1,
                "kind": kind_code("cut_in"),
                "sender": 1,
                "code": int(Code.CUT_IN_DETECTED),
                "value": math.nan,
            },
            "value",
        ),
    ],
)
def test_received_maneuver_messages_are_validated(
    key_sender: int | None, over: dict[str, Any], reason: str | None
) -> None:
    assert PLAN is not None
    why = problem(PLAN, key_sender, _maneuver(**over))
    assert (why[0] if why else None) == reason


@dataclass
class FakeBus:
    """Subscriptions and sends of a bus, without Zenoh."""

    handlers: dict[str, Any] = field(default_factory=dict)
    sent: list[tuple[str, str, dict[str, Any]]] = field(default_factory=list)

    def subscribe(self, pattern: str, handler: Any) -> None:
        self.handlers[pattern] = handler

    def declare(self, key: str) -> None:
        self.declared = key

    def send(self, key: str, name: str, **fields: Any) -> None:
        self.sent.append((key, name, fields))


def _arrive(bus: FakeBus, j: int, m: Any) -> None:
    key = keys.vehicle(PID, j, "maneuver")
    bus.handlers[key](Received(key, j, "maneuver", m, b"", 0))


def test_messages_are_delivered_after_the_delay_and_bad_ones_dropped() -> None:
    plan = plan_of(config([JOIN_MIDDLE]))
    assert plan is not None
    assert plan.delay == pytest.approx(0.05)
    bus, events = FakeBus(), []
    node = ManeuverNode(plan, 0, bus, PID, events.append)  # type: ignore[arg-type]
    assert sorted(bus.handlers) == [keys.vehicle(PID, j, "maneuver") for j in (1, 2, 3)]
    held = {1: (2.0, 10.0, 5.0)}
    _arrive(bus, 2, _maneuver(t=2.0))
    _arrive(bus, 3, _maneuver(t=2.0))  # forged sender field
    node.tick(observation(2.02, 20.0, 5.0, 4.5, held))  # sent 0.02 s ago: held back
    assert not bus.sent
    assert node.dropped == {"sender": 1, "slot": 0, "value": 0}
    assert any(e.get("maneuver_dropped") == "sender" for e in events)
    node.tick(observation(2.05, 20.0, 5.0, 4.5, held))  # Δ later: the leader accepts
    (key, name, fields), *_ = bus.sent
    assert (key, name) == (keys.vehicle(PID, 0, "maneuver"), "Maneuver")
    assert (fields["code"], fields["receiver"], fields["sender"]) == (Code.JOIN_ACCEPT, ALL, 0)
    assert fields["kind"] == kind_code("join")
    assert [e["code"] for e in events if e.get("message") == "rx"] == ["join_request"]
    assert [e["code"] for e in events if e.get("message") == "tx"] == ["join_accept"]


# ---------------------------------------------------------------------------- sensing
def _body(p: float, lane: int, slot: int, length: float = 0.0, v: float = 0.0) -> Body:
    return Body(0.0, p, v, 0.0, lane, length, slot)


def test_range_follows_the_lanes() -> None:
    bodies = [_body(30.0, 0, 0), _body(22.0, 1, 1), _body(15.0, 0, -1, length=1.0)]
    # lane 0: the nearest lane-0 body ahead, traffic included (rear at 14 m)
    assert range_ahead(0.0, 10.0, 0, 2, bodies) == pytest.approx(4.0)
    # a joiner in lane 1 tracks the nearest lane-0 platoon slot ahead of its slot
    assert range_ahead(0.0, 10.0, 1, 2, bodies, tracks=True) == pytest.approx(20.0)
    # a leaver in lane 1 sees what is ahead in lane 1
    assert range_ahead(0.0, 10.0, 1, 2, bodies) == pytest.approx(12.0)
    assert range_ahead(0.0, 40.0, 0, 2, bodies) == math.inf
    # extrapolated with its speed to the reading's time
    assert range_ahead(1.0, 10.0, 0, 1, [_body(15.0, 0, 0, v=2.0)]) == pytest.approx(7.0)


# ---------------------------------------------------------------------------- the intruder
def test_intruder_appears_in_the_gap_changes_lanes_and_brakes_exactly() -> None:
    cfg = config([{**CUT_IN, "accel": -0.5, "brake": 2.0}])
    plan = plan_of(cfg)
    assert plan is not None
    assert traffic_count(cfg) == 1
    x = plan.traffic[0]
    mo = Intruding(x, 0.9)
    assert (x.start, x.enter, x.exit) == (3.0, 5.0, 11.0)
    mo.place(3.0, 100.0, 5.0, 4.5)
    assert mo.p == pytest.approx(100.0 + 2.25 + 0.5)  # centred in the gap (length 1 m)
    assert [mo.lane(t) for t in (3.0, 4.9, 5.0, 10.9, 11.0, 30.0)] == [1, 1, 0, 0, 1, 1]
    assert [mo.command(t) for t in (4.9, 5.0, 6.9, 7.0)] == [0.0, -0.5, -0.5, 0.0]
    mo.advance(5.0)
    assert (mo.v, mo.a) == (5.0, 0.0)
    steps = Intruding(x, 0.9)
    steps.place(3.0, 100.0, 5.0, 4.5)
    for k in range(1, 901):  # 0.01 s steps to 12 s: the same exact solution
        steps.advance(3.0 + 0.01 * k)
    mo.advance(12.0)
    assert (mo.p, mo.v, mo.a) == pytest.approx((steps.p, steps.v, steps.a), abs=1e-9)
    assert 4.0 < mo.v < 5.0  # it braked, and settles at its lower speed


# ---------------------------------------------------------------------------- keys
def test_the_traffic_principal_signs_its_own_truth_and_reads_the_platoon() -> None:
    n, k = 4, 1
    truth = keys.traffic(PID, k, "truth")
    assert keys.sender(truth) == "traffic/1"
    assert keys.traffic_index(truth) == k
    assert keys.parse(truth) == (None, "truth")
    ring = Keyring.of(SECRET, keys.traffic_principal(k), n, traffic=2)
    att = ring.sign(truth, b"m", boot=1, seq=1, stamp_ns=0)
    for r in ("gcs", "vehicle/3"):
        assert Keyring.of(SECRET, r, n, traffic=2).check(truth, b"m", att)[0] is Verdict.OK
    with pytest.raises(Exception, match="may not send"):
        ring.sign(keys.vehicle(PID, 1, "truth"), b"m", boot=1, seq=1, stamp_ns=0)
    # it checks what the GCS and the vehicles tag for it ...
    cmd = keys.gcs_command(PID)
    gcs = Keyring.of(SECRET, "gcs", n, traffic=2)
    assert ring.check(cmd, b"c", gcs.sign(cmd, b"c", boot=1, seq=1, stamp_ns=0))[0] is Verdict.OK
    # ... and cannot pose as the GCS to a vehicle
    forged = ring.sign(truth, b"c", boot=1, seq=1, stamp_ns=0)
    assert Keyring.of(SECRET, "vehicle/1", n, traffic=2).check(cmd, b"c", forged)[0] is (
        Verdict.FORGED
    )
    # a keyring that does not tag for traffic leaves the traffic process deaf
    plain = Keyring.of(SECRET, "gcs", n)
    assert ring.check(cmd, b"c", plain.sign(cmd, b"c", boot=1, seq=1, stamp_ns=0))[0] is (
        Verdict.FORGED
    )
    back = Keyring.from_env(ring.to_env())
    assert (back.principal, back.vehicles, back.traffic) == ("traffic/1", n, 2)


# ---------------------------------------------------------------------------- steering
def _decide(sup: Supervisor, steering: Steering | None, newest: dict[int, Beacon]) -> float:
    est = Estimate(10.0, 20.0, 5.0, 0.0, 4.5, 0.0)
    return sup.decide(10.0, est, est, 0.0, newest, running=True, steering=steering).u


def test_the_supervisor_applies_the_agents_steering_as_the_pipeline() -> None:
    cfg = config([LEAVE_MIDDLE], safety=False)
    i, n = 3, cfg.n
    sup = Supervisor(cfg, i)
    # the union of MPF r = 2 over the phases {0, 1, 2, 3} and {0, 1, 3}
    assert list(sup.nbrs) == list(topology_of(cfg).neighbors[i]) == [0, 1, 2]
    gap = 0.78 * 5.0 + 0.6  # [m] the desired gap at 5 m/s (length 0)

    def at(p: float) -> Beacon:
        return Beacon(9.95, p, 5.0, 0.0, 0.0)

    newest = {0: at(20.0 + 3 * gap), 1: at(20.0 + 2 * gap), 2: at(20.0 + gap + 0.1)}
    ones, zeros, listen = np.ones(n), np.zeros(n), np.ones(n, dtype=np.bool_)
    plain = _decide(Supervisor(cfg, i), None, newest)
    assert plain == pytest.approx(0.1 * 0.1)  # kp x the 0.1 m of slot 2 (on its link only)
    assert _decide(sup, Steering(ones, zeros, listen), newest) == pytest.approx(plain)
    # slot 2 gone (w = 0, its link off): the law closes over it
    w = ones.copy()
    w[2] = 0.0
    off = listen.copy()
    off[2] = False
    gone = Steering(w, zeros, off)
    assert _decide(sup, gone, newest) == pytest.approx(2 * 0.1 * gap)  # a gap too far, twice
    closed = {0: at(20.0 + 2 * gap), 1: at(20.0 + gap)}
    assert _decide(sup, gone, closed) == pytest.approx(0.0, abs=1e-12)
    # the off link is neither known nor stale: the law's command, not the fallback's
    est = Estimate(10.0, 20.0, 5.0, 0.0, gap, 0.0)
    decision = sup.decide(10.0, est, est, 0.0, closed, running=True, steering=gone)
    assert not decision.known[2]
    assert decision.mode == VehicleMode.CACC
    # an extra gap e in front of the own slot asks for more room: a lower command
    e = zeros.copy()
    e[i] = 2.0
    assert _decide(sup, Steering(ones, e, listen), newest) == pytest.approx(plain - 3 * 0.1 * 2)
    # an override replaces the command after the law and the safety stage
    over = Steering(ones, zeros, listen, override=-0.3)
    assert _decide(sup, over, newest) == -0.3


def test_the_safety_stage_hears_the_nearest_present_slot_ahead() -> None:
    cfg = config([LEAVE_MIDDLE])
    sup = Supervisor(cfg, 3)
    n = cfg.n
    off = np.ones(n, dtype=np.bool_)
    off[2] = False
    assert sup.safety_link == sup.pred_link == sup.link_of[2]
    sup.steer(Steering(np.ones(n), np.zeros(n), off, ahead=1))  # slot 2 has left
    assert sup.safety_link == sup.link_of[1]
    sup.rx[sup.link_of[1]] = (0.0, 5.0, 0.0, 0.0)
    sup.rx_ts[:] = 9.9
    est = Estimate(10.0, 20.0, 5.0, 0.0, 0.78 * 5.0 + 0.6, 0.0)  # at the desired gap
    assert sup.supervise(10.0, est, 1.0) == 1.0  # a cruising predecessor heard: no action
    sup.steer(Steering(np.ones(n), np.zeros(n), off))  # the fixed i - 1: its link is off
    assert sup.safety_link == sup.link_of[2]
    # without a predecessor acceleration the barrier assumes the worst and brakes at the
    # desired gap (measured: -3 m/s^2 up to 5.5 m at 5 m/s): the leave's gap never closes
    assert sup.supervise(10.0, est, 1.0) < 0.0


def test_the_gcs_shows_each_vehicles_lane_and_phase() -> None:
    model = PlatoonModel(lengths=[0.0, 0.0, 0.0])
    ms = 1_000_000
    model.feed("heartbeat", 2, msgs.make(
        "Heartbeat", vehicle=2, seq=1, stamp_ns=100 * ms, t=0.1, mode=2, started=True,
        recording=False,
    ), 101 * ms)  # fmt: skip
    model.feed("state", 2, msgs.make(
        "VehicleState", vehicle=2, seq=2, stamp_ns=150 * ms, t=0.15, p=1.0, v=1.0, a=0.0,
        u=0.0, gap=math.nan, mode=2, lane=1,
    ), 151 * ms)  # fmt: skip
    model.feed("status", 2, msgs.make(
        "VehicleStatus", vehicle=2, seq=3, stamp_ns=160 * ms, t=0.16, mode=2, alarm=0,
        alarm_text="", controller_ticks=1, controller_missed=0, lowlevel_ticks=5,
        lowlevel_missed=0, gains_accepted=0, gains_refused=0, senders=[], lane=1,
        phase="approach",
    ), 161 * ms)  # fmt: skip
    view = model.snapshot(170 * ms).vehicle(2)
    assert (view.lane, view.phase) == (1, "approach")
    assert model.snapshot(170 * ms).vehicle(1).lane == 0
    assert model.snapshot(170 * ms).to_dict()["vehicles"][2]["phase"] == "approach"
