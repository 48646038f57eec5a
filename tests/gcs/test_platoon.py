"""PlatoonModel, the one GCS reducer: which message each field is read from, silence is lost."""

from __future__ import annotations

import math
from typing import Any

from platoonlab.gcs.platoon import PlatoonModel
from platoonlab.io import msgs

MS = 1_000_000  # [ns]
CACC = msgs.constant("VehicleState", "MODE_CACC")
ACC = msgs.constant("VehicleState", "MODE_ACC")
ESTOP = msgs.constant("VehicleState", "MODE_ESTOP")


def state(i: int, stamp_ns: int, p: float, mode: int = CACC) -> Any:
    return msgs.make(
        "VehicleState",
        vehicle=i,
        seq=stamp_ns,
        stamp_ns=stamp_ns,
        t=stamp_ns / 1e9,
        p=p,
        v=1.0,
        a=0.0,
        u=0.0,
        gap=math.nan,
        mode=mode,
    )


def cmd(i: int, stamp_ns: int, gap: float, mode: int = CACC) -> Any:
    return msgs.make(
        "ControlCommand", vehicle=i, seq=stamp_ns, stamp_ns=stamp_ns, t=stamp_ns / 1e9,
        u=0.1, u_applied=0.1, v_ref=1.0, p_est=0.0, v_est=1.0, a_est=0.0, gap=gap,
        spacing_error=gap - 1.0, mode=mode, period=0.1,
    )  # fmt: skip


def beat(i: int, stamp_ns: int, mode: int = CACC, started: bool = True) -> Any:
    return msgs.make(
        "Heartbeat",
        vehicle=i,
        seq=stamp_ns,
        stamp_ns=stamp_ns,
        t=stamp_ns / 1e9,
        mode=mode,
        started=started,
        recording=False,
    )


def status(i: int, stamp_ns: int, alarm: str, controller_missed: int) -> Any:
    code = msgs.constant("VehicleStatus", "ALARM_DEADLINE" if alarm else "ALARM_NONE")
    return msgs.make(
        "VehicleStatus", vehicle=i, seq=stamp_ns, stamp_ns=stamp_ns, t=stamp_ns / 1e9,
        mode=CACC, alarm=code, alarm_text=alarm, controller_ticks=30,
        controller_missed=controller_missed, lowlevel_ticks=150, lowlevel_missed=1,
        gains_accepted=0, gains_refused=0, senders=[],
    )  # fmt: skip


def test_an_older_message_arriving_late_does_not_replace_a_newer_one() -> None:
    model = PlatoonModel(lengths=[0.0, 0.0])
    model.feed("state", 1, state(1, 200 * MS, p=2.0), 201 * MS)
    model.feed("state", 1, state(1, 100 * MS, p=1.0), 202 * MS)
    assert model.snapshot(210 * MS).vehicle(1).p == 2.0


def test_the_snapshot_depends_on_the_messages_not_on_their_arrival_order() -> None:
    # Live feeds arrival order, replay bag order: the same messages, the same snapshot.
    fed = [
        ("heartbeat", 1, beat(1, 100 * MS), 101 * MS),
        ("state", 1, state(1, 150 * MS, p=1.0), 152 * MS),
        ("cmd", 1, cmd(1, 160 * MS, gap=2.0), 161 * MS),
        ("state", 1, state(1, 250 * MS, p=1.1, mode=ACC), 251 * MS),
        ("cmd", 1, cmd(1, 140 * MS, gap=2.5), 253 * MS),
        ("status", 1, status(1, 200 * MS, "controller missed 2 deadlines", 2), 255 * MS),
    ]
    a, b = PlatoonModel(lengths=[4.0, 4.0]), PlatoonModel(lengths=[4.0, 4.0])
    for topic, i, msg, rx in fed:
        a.feed(topic, i, msg, rx)
    for topic, i, msg, rx in reversed(fed):
        b.feed(topic, i, msg, rx)
    assert a.snapshot(300 * MS).to_dict() == b.snapshot(300 * MS).to_dict()
    v = a.snapshot(300 * MS).vehicle(1)
    assert (v.t, v.p, v.mode, v.gap, v.spacing_error) == (0.25, 1.1, "acc", 2.0, 1.0)
    assert (v.alarm, v.controller_missed, v.lowlevel_missed) == (
        "controller missed 2 deadlines",
        2,
        1,
    )


def test_the_mode_is_the_beacons_so_it_belongs_to_the_shown_t() -> None:
    # A ControlCommand (or heartbeat) newer than the beacon names the mode of a later
    # instant than t, p, v: the view keeps the beacon's (the drift replay used to have).
    model = PlatoonModel(lengths=[0.0, 0.0])
    model.feed("heartbeat", 1, beat(1, 100 * MS), 100 * MS)
    assert model.snapshot(110 * MS).vehicle(1).mode == "cacc"  # no beacon yet: heartbeat
    model.feed("state", 1, state(1, 150 * MS, p=0.0, mode=CACC), 150 * MS)
    model.feed("cmd", 1, cmd(1, 170 * MS, gap=1.0, mode=ESTOP), 170 * MS)
    model.feed("heartbeat", 1, beat(1, 180 * MS, mode=ESTOP), 180 * MS)
    v = model.snapshot(190 * MS).vehicle(1)
    assert (v.t, v.mode) == (0.15, "cacc")
    model.feed("state", 1, state(1, 250 * MS, p=0.0, mode=ESTOP), 250 * MS)
    v = model.snapshot(260 * MS).vehicle(1)
    assert (v.t, v.mode) == (0.25, "estop")


def test_a_vehicle_is_lost_once_its_heartbeats_stop_for_the_timeout() -> None:
    model = PlatoonModel(lengths=[0.0, 0.0], heartbeat_timeout=1.0)
    model.feed("heartbeat", 1, beat(1, 100 * MS), 100 * MS)
    model.feed("heartbeat", 0, beat(0, 100 * MS), 100 * MS)
    alive = model.snapshot(1_100 * MS)  # exactly 1.0 s of silence: still alive
    assert alive.vehicle(1).mode == "cacc"
    assert alive.vehicle(1).alive
    model.feed("heartbeat", 0, beat(0, 1_150 * MS), 1_150 * MS)
    lost = model.snapshot(1_200 * MS)
    assert lost.vehicle(1).mode == "lost"
    assert not lost.vehicle(1).alive
    assert lost.vehicle(0).mode == "cacc"
    assert [a.kind for a in lost.alarms] == ["lost"]
    assert lost.stamp_ns == 1_200 * MS


def test_started_is_the_heartbeats_flag_and_t_the_newest_beacons() -> None:
    # Between START and platform time zero the clocks are started while t is still 0.
    model = PlatoonModel(lengths=[0.0, 0.0])
    model.feed("heartbeat", 0, beat(0, 100 * MS, started=False), 100 * MS)
    assert not model.snapshot(110 * MS).started
    model.feed("heartbeat", 1, beat(1, 120 * MS, started=True), 120 * MS)
    snap = model.snapshot(130 * MS)
    assert (snap.started, snap.t) == (True, 0.0)
    model.feed("state", 0, state(0, 200 * MS, p=0.0), 200 * MS)
    model.feed("cmd", 1, cmd(1, 300 * MS, gap=1.0), 300 * MS)
    assert model.snapshot(310 * MS).t == 0.2  # beacons only: the cmd's t is no state


def test_messages_of_unknown_topics_and_vehicles_are_ignored() -> None:
    model = PlatoonModel(lengths=[0.0])
    assert not model.feed("command", 0, state(0, 1, 0.0), 1)
    assert not model.feed("state", 5, state(5, 1, 0.0), 1)
    assert not model.feed("state", None, state(0, 1, 0.0), 1)
    snap = model.snapshot(2)
    assert math.isnan(snap.vehicle(0).p)
    assert snap.vehicle(0).mode == "lost"  # never heard of
    assert [a.text for a in snap.alarms] == ["vehicle 0: no heartbeat yet"]


def test_reset_forgets_everything() -> None:
    model = PlatoonModel(lengths=[0.0])
    model.feed("heartbeat", 0, beat(0, 100 * MS), 100 * MS)
    model.feed("state", 0, state(0, 100 * MS, p=3.0), 100 * MS)
    model.reset()
    v = model.snapshot(110 * MS).vehicle(0)
    assert (v.mode, v.alive, math.isnan(v.p)) == ("lost", False, True)
