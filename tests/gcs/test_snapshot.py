"""Snapshot alarms and JSON: the rules of platoonlab.gcs.snapshot, case by case."""

from __future__ import annotations

import json
import math
from dataclasses import replace

from platoonlab.gcs.snapshot import (
    LOST,
    MODES,
    LinkView,
    Snapshot,
    Thresholds,
    VehicleView,
    mode_label,
)
from platoonlab.io import msgs

NAN = math.nan


def vehicle(i: int, gap: float = NAN, mode: str = "cacc", alive: bool = True) -> VehicleView:
    return VehicleView(
        index=i, mode=mode, alive=alive, t=1.0, p=0.0, v=1.0, a=0.0, u=0.0, gap=gap,
        spacing_error=NAN, length=0.0, heartbeat_age=0.1,
    )  # fmt: skip


def snap(vehicles: tuple[VehicleView, ...], links: tuple[LinkView, ...] = ()) -> Snapshot:
    return Snapshot(
        0, 1.0, "live", True, False, vehicles, links, thresholds=Thresholds(gap_min=1.0)
    )


def test_mode_labels_follow_the_vehicle_state_constants() -> None:
    # platoonlab_msgs/msg/VehicleState.msg: MODE_IDLE=0 ... MODE_STOPPED=7
    names = ["IDLE", "LEADER", "CACC", "ACC", "STOP", "ESTOP", "FAULT", "STOPPED"]
    codes = [msgs.constant("VehicleState", f"MODE_{n}") for n in names]
    assert [mode_label(c) for c in codes] == [n.lower() for n in names]
    assert mode_label(9) == "unknown(9)"
    assert tuple(names) == MODES  # as the page prints them
    assert LOST == "lost"


def test_a_vehicle_alarm_is_raised_naming_the_vehicle() -> None:
    # VehicleStatus.alarm_text (fault, missed deadlines, refused gains) reaches the page.
    quiet, loud = vehicle(1), replace(vehicle(2), alarm="controller missed 3 deadlines")
    alarms = snap((vehicle(0), quiet, loud)).alarms
    assert [(a.kind, a.text) for a in alarms] == [
        ("vehicle", "vehicle 2: controller missed 3 deadlines")
    ]


def test_no_alarm_when_every_gap_is_above_the_threshold() -> None:
    assert snap((vehicle(0), vehicle(1, gap=1.2), vehicle(2, gap=1.0))).alarms == ()


def test_gap_below_the_threshold_raises_one_alarm_naming_the_vehicle() -> None:
    alarms = snap((vehicle(0), vehicle(1, gap=0.99), vehicle(2, gap=3.0))).alarms
    assert [(a.kind, a.text.split(":")[0]) for a in alarms] == [("gap", "vehicle 1")]


def test_stale_link_and_lost_vehicle_raise_alarms() -> None:
    links = (
        LinkView(1, 0, 0.001, 0.001, 0.0, 0.05, stale=False),
        LinkView(2, 1, 0.001, 0.001, 0.0, 0.9, stale=True),
    )
    alarms = snap((vehicle(0), vehicle(1, mode=LOST, alive=False), vehicle(2)), links).alarms
    assert sorted(a.kind for a in alarms) == ["lost", "stale-link"]
    assert any("1→2" in a.text for a in alarms)


def test_json_has_no_nan_and_round_trips() -> None:
    data = snap((vehicle(0), vehicle(1, gap=2.0))).to_dict()
    text = json.dumps(data, allow_nan=False)  # raises on NaN / inf
    back = json.loads(text)
    assert back["vehicles"][0]["gap"] is None
    assert back["vehicles"][1]["gap"] == 2.0
    assert back["alarms"] == []
