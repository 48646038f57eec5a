"""PlatoonView: the newest message of each kind wins, silence means LOST."""

from __future__ import annotations

import math
from typing import Any

from platoonlab.gcs.view import PlatoonView
from platoonlab.io import msgs

MS = 1_000_000  # [ns]
CACC = msgs.constant("VehicleState", "MODE_CACC")
ESTOP = msgs.constant("VehicleState", "MODE_ESTOP")


def state(i: int, stamp_ns: int, p: float, mode: int = CACC) -> Any:
    return msgs.make(
        "VehicleState",
        vehicle=i,
        seq=stamp_ns,
        stamp_ns=stamp_ns,
        t=stamp_ns * 1e-9,
        p=p,
        v=1.0,
        a=0.0,
        u=0.0,
        gap=math.nan,
        mode=mode,
    )


def beat(i: int, stamp_ns: int, mode: int = CACC) -> Any:
    return msgs.make(
        "Heartbeat",
        vehicle=i,
        seq=stamp_ns,
        stamp_ns=stamp_ns,
        t=stamp_ns * 1e-9,
        mode=mode,
        started=True,
        recording=False,
    )


def test_an_older_message_arriving_late_does_not_replace_a_newer_one() -> None:
    view = PlatoonView(lengths=[0.0, 0.0])
    view.feed("state", 1, state(1, 200 * MS, p=2.0), 201 * MS)
    view.feed("state", 1, state(1, 100 * MS, p=1.0), 202 * MS)
    assert view.snapshot(210 * MS).vehicle(1).p == 2.0


def test_a_vehicle_is_lost_once_its_heartbeats_stop_for_the_timeout() -> None:
    view = PlatoonView(lengths=[0.0, 0.0], heartbeat_timeout=1.0)
    view.feed("heartbeat", 1, beat(1, 100 * MS), 100 * MS)
    view.feed("heartbeat", 0, beat(0, 100 * MS), 100 * MS)
    alive = view.snapshot(1_100 * MS)  # exactly 1.0 s of silence: still alive
    assert alive.vehicle(1).mode == "CACC"
    assert alive.vehicle(1).alive
    view.feed("heartbeat", 0, beat(0, 1_150 * MS), 1_150 * MS)
    lost = view.snapshot(1_200 * MS)
    assert lost.vehicle(1).mode == "LOST"
    assert not lost.vehicle(1).alive
    assert lost.vehicle(0).mode == "CACC"
    assert [a.kind for a in lost.alarms] == ["lost"]


def test_mode_comes_from_the_newest_message_of_any_kind() -> None:
    view = PlatoonView(lengths=[0.0, 0.0])
    view.feed("heartbeat", 1, beat(1, 100 * MS), 100 * MS)
    view.feed("state", 1, state(1, 150 * MS, p=0.0, mode=ESTOP), 150 * MS)
    assert view.snapshot(160 * MS).vehicle(1).mode == "ESTOP"


def test_messages_of_unknown_topics_and_vehicles_are_ignored() -> None:
    view = PlatoonView(lengths=[0.0])
    assert not view.feed("command", 0, state(0, 1, 0.0), 1)
    assert not view.feed("state", 5, state(5, 1, 0.0), 1)
    snap = view.snapshot(2)
    assert math.isnan(snap.vehicle(0).p)
    assert snap.vehicle(0).mode == "LOST"  # never heard of
    assert [a.text for a in snap.alarms] == ["vehicle 0: no heartbeat yet"]
