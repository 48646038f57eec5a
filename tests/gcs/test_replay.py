"""Replay of a bag written with the real writer: the closed-form platoon of conftest.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.errors import InputError
from platoonlab.gcs.replay import ReplaySource, load
from platoonlab.gcs.source import Command, parse

from .conftest import SyntheticRun


class FakeClock:
    """A monotonic clock the test moves by hand [s]."""

    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def source(run: SyntheticRun, clock: FakeClock, speed: float = 1.0) -> ReplaySource:
    return ReplaySource(
        load(run.path), lengths=[run.length] * run.vehicles, clock=clock, speed=speed
    )


def test_load_keeps_each_message_once(synthetic_run: SyntheticRun) -> None:
    rec = load(synthetic_run.path)
    steps = round(synthetic_run.duration * synthetic_run.rate) + 1
    n = synthetic_run.vehicles
    # per step: state + heartbeat of every vehicle, cmd + links of every follower; the
    # predecessor's beacon recorded again by each follower is a duplicate (same topic, seq)
    assert len(rec.messages) == steps * (2 * n + 2 * (n - 1))
    assert rec.vehicles == n
    assert rec.duration == pytest.approx(synthetic_run.duration)


def test_replay_shows_the_recorded_positions_at_the_replayed_time(
    synthetic_run: SyntheticRun,
) -> None:
    clock = FakeClock()
    src = source(synthetic_run, clock)
    clock.now += 2.0
    snap = src.snapshot()
    assert snap.t == pytest.approx(2.0)
    for i in range(synthetic_run.vehicles):
        v = snap.vehicle(i)
        assert v.p == pytest.approx(synthetic_run.position(i, 2.0))  # p_i = V t - i (hV+d+L)
        assert v.mode == ("leader" if i == 0 else "cacc")
    assert snap.vehicle(1).gap == pytest.approx(synthetic_run.gap)
    assert snap.vehicle(1).spacing_error == 0.0
    assert [(ln.sender, ln.receiver) for ln in snap.links] == [(0, 1), (1, 2)]
    assert snap.recording
    assert snap.started


def test_pause_freezes_and_speed_scales_the_replay_clock(synthetic_run: SyntheticRun) -> None:
    clock = FakeClock()
    src = source(synthetic_run, clock, speed=2.0)
    clock.now += 0.5
    assert src.snapshot().t == pytest.approx(1.0)  # 0.5 s of wall clock at 2x
    src.command(Command("pause"))
    clock.now += 1.0
    assert src.snapshot().t == pytest.approx(1.0)
    src.command(parse({"command": "speed", "value": 0.5}))
    src.command(Command("resume"))
    clock.now += 1.0
    assert src.snapshot().t == pytest.approx(1.5)


def test_seek_back_replays_from_the_start_and_stops_at_the_end(
    synthetic_run: SyntheticRun,
) -> None:
    clock = FakeClock()
    src = source(synthetic_run, clock)
    clock.now += 3.0
    assert src.snapshot().t == pytest.approx(3.0)
    src.command(Command("seek", value=1.0))
    snap = src.snapshot()
    assert snap.t == pytest.approx(1.0)
    assert snap.vehicle(0).p == pytest.approx(synthetic_run.position(0, 1.0))
    clock.now += 100.0
    end = src.snapshot()
    assert end.t == pytest.approx(synthetic_run.duration)
    assert end.replay is not None
    assert end.replay["ended"]


def test_replay_refuses_live_commands_and_bad_values(synthetic_run: SyntheticRun) -> None:
    src = source(synthetic_run, FakeClock())
    with pytest.raises(InputError, match="estop: not available when replaying"):
        src.command(Command("estop"))
    with pytest.raises(InputError, match="speed must be in"):
        src.command(Command("speed", value=0.0))
    with pytest.raises(InputError, match="seek position"):
        src.command(Command("seek", value=-1.0))


def test_a_folder_without_bags_is_an_input_error(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such bag folder"):
        load(tmp_path / "nothing")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no vehicle messages"):
        load(tmp_path / "empty")
