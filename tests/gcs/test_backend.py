"""The GCS backend's snapshot, liveness and command validation (one real Zenoh session)."""

from __future__ import annotations

import asyncio
import math
from collections.abc import Iterator
from pathlib import Path

import pytest

from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError
from platoonlab.gcs.backend import GcsBackend
from platoonlab.gcs.live import LiveSource
from platoonlab.gcs.platoon import PlatoonModel
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import wall_ns
from platoonlab.runtime.launch import free_port

PID = "platoon"


@pytest.fixture
def backend(paper_path: Path) -> Iterator[GcsBackend]:
    config = load_config(paper_path)
    with Bus([f"tcp/127.0.0.1:{free_port()}"], [], b"k" * 32) as bus:
        yield GcsBackend(config, bus, update_rate=1e6)


def _rx(i: int, topic: str, rx_ns: int | None = None, **fields: object) -> Received:
    key = keys.vehicle(PID, i, topic)
    msg = msgs.make(keys.MSGTYPE[topic], vehicle=i, seq=1, stamp_ns=0, **fields)
    return Received(key, i, topic, msg, msgs.encode(msg), wall_ns() if rx_ns is None else rx_ns)


def _heartbeat(i: int, rx_ns: int | None = None) -> Received:
    mode = msgs.constant("VehicleState", "MODE_CACC")
    return _rx(i, "heartbeat", rx_ns, t=1.0, mode=mode, started=True, recording=False)


def test_vehicles_without_fresh_heartbeats_are_lost(backend: GcsBackend) -> None:
    assert [v.mode for v in backend.snapshot().vehicles] == ["lost"] * 4
    backend._rx(_heartbeat(1))
    backend._rx(_heartbeat(2, rx_ns=wall_ns() - 2_000_000_000))  # 2 s > heartbeat_timeout
    snap = backend.snapshot().vehicles
    assert (snap[1].alive, snap[1].mode) == (True, "cacc")
    assert (snap[2].alive, snap[2].mode) == (False, "lost")
    assert snap[2].heartbeat_age >= 2.0


def test_state_command_and_links_fill_the_snapshot(backend: GcsBackend) -> None:
    backend._rx(_heartbeat(1))
    acc = msgs.constant("VehicleState", "MODE_ACC")
    backend._rx(_rx(1, "state", t=2.0, p=-0.6, v=1.0, a=0.1, u=0.2, gap=0.9, mode=acc))
    backend._rx(
        _rx(
            1,
            "cmd",
            t=2.0,
            u=0.2,
            u_applied=0.2,
            v_ref=1.0,
            p_est=-0.6,
            v_est=1.0,
            a_est=0.1,
            gap=0.9,
            spacing_error=-0.48,
            mode=acc,
            period=0.1,
        )
    )
    link = msgs.make(
        "Link",
        sender=0,
        received=9,
        lost=1,
        loss=0.1,
        delay_last=0.001,
        delay_mean=0.002,
        delay_max=0.003,
        age=0.12,
        stale=False,
    )
    backend._rx(_rx(1, "links", t=2.0, links=[link], forged=1, replayed=2, malformed=0))
    snap = backend.snapshot()
    v1 = snap.vehicles[1]
    assert (v1.p, v1.v, v1.mode, v1.spacing_error, v1.dropped) == (-0.6, 1.0, "acc", -0.48, 3)
    assert [(ln.sender, ln.receiver, ln.loss) for ln in snap.links] == [(0, 1, 0.1)]
    assert snap.to_dict()["vehicles"][0]["p"] is None  # NaN -> null for JSON
    assert math.isnan(snap.vehicles[0].p)


def test_bad_gain_raises_and_sends_nothing(backend: GcsBackend) -> None:
    key = keys.gcs_command(PID)
    before = backend.bus.next_seq(key)
    with pytest.raises(ConfigError, match=r"^controller\.kp: must be > 0, got -0\.1$"):
        backend.set_gains({"kp": -0.1})
    with pytest.raises(ConfigError, match=r"controller\.kq: unknown key"):
        backend.set_gains({"kq": 0.1}, target=2)
    assert backend.bus.next_seq(key) == before
    backend.set_gains({"kp": 0.2}, target=2)
    assert backend.bus.next_seq(key) == before + 1
    assert backend.gains[2].kp == 0.2  # type: ignore[attr-defined]
    assert backend.gains[1].kp == 0.1  # type: ignore[attr-defined]


def test_unknown_command_and_target_are_refused(backend: GcsBackend) -> None:
    with pytest.raises(ConfigError, match="unknown GCS command 'launch'"):
        backend.command("launch")
    with pytest.raises(ConfigError, match=r"target: must be -1 or 0\.\.3, got 4"):
        backend.command("estop", target=4)


def test_asyncio_queue_gets_snapshots(backend: GcsBackend) -> None:
    async def main() -> int:
        q = backend.queue(asyncio.get_running_loop())
        backend._rx(_heartbeat(3))
        snap = await asyncio.wait_for(q.get(), timeout=5.0)
        return sum(v.alive for v in snap.vehicles)

    assert asyncio.run(main()) == 1


@pytest.mark.parametrize(
    ("gains", "target", "message"),
    [
        ({"ka": math.inf}, -1, r"^controller\.ka: must be finite, got inf$"),
        ({"kp": math.nan}, 2, r"^controller\.kp: must be finite, got nan$"),
        ({"kv": -math.inf}, 3, r"^controller\.kv: must be finite, got -inf$"),
        ({"kp": 1e300}, -1, r"^controller\.kp: must be <= 10 at run time, got 1e\+300$"),
        ({"ka": 10.01}, 1, r"^controller\.ka: must be <= 10 at run time, got 10\.01$"),
        ({}, -1, r"^gains: give at least one gain$"),
        (
            {"kp": 10.0, "kv": 0.0, "ka": 0.0},
            -1,
            r"^gains: with kp = 10, kv = 0, ka = 0 on every vehicle the platoon is not"
            r" internally stable \(exact analysis at delay 0\.05 s: 6 roots in the right"
            r" half-plane\); nothing sent$",
        ),
    ],
)
def test_absurd_or_destabilising_gains_are_refused_and_nothing_is_sent(
    backend: GcsBackend, gains: dict[str, float], target: int, message: str
) -> None:
    key = keys.gcs_command(PID)
    before = (backend.bus.next_seq(key), [g.model_dump() for g in backend.gains])
    with pytest.raises(ConfigError, match=message):
        backend.set_gains(gains, target=target)
    assert (backend.bus.next_seq(key), [g.model_dump() for g in backend.gains]) == before


def test_one_vehicle_can_destabilise_the_platoon_too(backend: GcsBackend) -> None:
    # vehicle 3 alone without damping: the exact analysis looks at the whole platoon
    with pytest.raises(ConfigError, match=r"on vehicle 3 the platoon is not internally stable"):
        backend.set_gains({"kp": 10.0, "kv": 0.0, "ka": 0.0}, target=3)
    backend.set_gains({"kp": 0.15}, target=3)  # stable: sent
    assert backend.gains[3].kp == 0.15  # type: ignore[attr-defined]


def _with_controller(paper_path: Path, tmp_path: Path, controller: str) -> Config:
    linear = 'kind = "linear"\nkp = 0.1\nkv = 0.61\nka = 0.41\n'
    text = paper_path.read_text(encoding="utf-8")
    assert linear in text
    path = tmp_path / "platoon.toml"
    path.write_text(text.replace(linear, controller), encoding="utf-8")
    return load_config(path)


def test_gains_of_a_law_the_analysis_does_not_cover_cannot_change_at_run_time(
    paper_path: Path, tmp_path: Path
) -> None:
    # The toy controller of tests/extensions offers no linearisation (no ``linearize``).
    toy = Path(__file__).resolve().parents[1] / "extensions" / "toys" / "error_form.py"
    gains = "kp = 0.1\nkv = 0.61\nka = 0.41\n"
    config = _with_controller(paper_path, tmp_path, f'kind = "{toy}:Opaque"\n{gains}')
    with Bus([f"tcp/127.0.0.1:{free_port()}"], [], b"k" * 32) as bus:
        backend = GcsBackend(config, bus, update_rate=1e6)
        with pytest.raises(ConfigError, match=r"^gains: run-time changes need the exact"):
            backend.set_gains({"kp": 0.3})


def test_gains_of_a_linearised_law_are_checked_by_the_exact_analysis(
    paper_path: Path, tmp_path: Path
) -> None:
    # Ploeg offers its linearisation: a run-time kp is checked, not refused outright.
    config = _with_controller(paper_path, tmp_path, 'kind = "ploeg"\nkp = 0.2\nkd = 0.7\n')
    with Bus([f"tcp/127.0.0.1:{free_port()}"], [], b"k" * 32) as bus:
        backend = GcsBackend(config, bus, update_rate=1e6)
        backend.set_gains({"kp": 0.3})
        assert backend.gains[1].kp == 0.3  # type: ignore[attr-defined]
        with pytest.raises(ConfigError, match=r"^controller\.kd: cannot be changed at run time$"):
            backend.set_gains({"kd": 0.5})


def test_vehicle_status_alarm_and_missed_deadlines_reach_the_page(backend: GcsBackend) -> None:
    # Issue 13 item 9: a vehicle's own alarm (VehicleStatus) becomes a GCS alarm.
    backend._rx(_heartbeat(2))
    fault = msgs.constant("VehicleStatus", "ALARM_DEADLINE")
    status = _rx(
        2,
        "status",
        t=3.0,
        mode=msgs.constant("VehicleState", "MODE_CACC"),
        alarm=fault,
        alarm_text="controller missed 4 deadlines",
        controller_ticks=30,
        controller_missed=4,
        lowlevel_ticks=150,
        lowlevel_missed=1,
        gains_accepted=0,
        gains_refused=0,
        senders=[],
    )
    backend._rx(status)
    v2 = backend.snapshot().vehicles[2]
    assert (v2.alarm, v2.controller_missed, v2.lowlevel_missed) == (
        "controller missed 4 deadlines",
        4,
        1,
    )
    page = LiveSource(backend).snapshot()
    assert ("vehicle", "vehicle 2: controller missed 4 deadlines") in [
        (a.kind, a.text) for a in page.alarms
    ]


def test_live_and_replay_fold_the_same_messages_into_the_same_snapshot(
    backend: GcsBackend,
) -> None:
    # Between START and platform time zero (START_LEAD), platform time is 0 while the
    # vehicles' clocks are started; then a braking vehicle: the beacon carries the applied
    # command, the controller's own output (ControlCommand.u) is 0 under a stop.
    stop = msgs.constant("VehicleState", "MODE_STOP")
    now = wall_ns()
    beat = _rx(1, "heartbeat", now, t=0.0, mode=stop, started=True, recording=False)
    state = _rx(1, "state", now, t=0.0, p=-0.6, v=0.8, a=-0.4, u=-0.5, gap=0.9, mode=stop)
    cmd = _rx(
        1, "cmd", now, t=0.0, u=0.0, u_applied=-0.45, v_ref=0.8, p_est=-0.6, v_est=0.8,
        a_est=-0.4, gap=0.9, spacing_error=-0.1, mode=stop, period=0.1,
    )  # fmt: skip
    replay = PlatoonModel.of(backend.config)
    for rec in (beat, state, cmd):
        backend._rx(rec)
        replay.feed(rec.topic, rec.vehicle, rec.msg, rec.rx_ns)
    live = LiveSource(backend).snapshot()
    shown = replay.snapshot(live.stamp_ns, source="live", gains=backend.shown_gains())
    assert live.to_dict() == shown.to_dict()  # one reducer: same messages, same snapshot
    assert live.started
    a = live.vehicle(1)
    assert (a.mode, a.u, a.p, a.gap, a.spacing_error) == ("stop", -0.5, -0.6, 0.9, -0.1)
