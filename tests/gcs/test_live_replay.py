"""A launched run and the replay of its bag show the same numbers (issue 14 item 4).

The paper's platoon (examples/paper_tpf.toml) runs as four vehicle processes at
``time_scale = 2`` with a bag, the page's server next to it. The test reads what the page
is sent (``GET /api/snapshot``, the JSON the WebSocket pushes) about 20 times per second
through the leader's step, a gain change the vehicles refuse (a ``VehicleStatus`` alarm)
and an e-stop. Then it replays the bag through :class:`~platoonlab.gcs.replay.ReplaySource`
and, at each live snapshot's wall-clock stamp (the bag's clock, so the same platform time),
holds every number of every vehicle to the replay's: t, p, v, a, u, gap, spacing error, mode,
liveness and heartbeat age, started, recording, dropped messages, the vehicle's own alarm
and missed deadlines, its incoming links and the page's alarms about it.
"""

from __future__ import annotations

import bisect
import http.client
import json
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from platoonlab.config import Config, load_config
from platoonlab.gcs.live import serve_backend
from platoonlab.gcs.platoon import PlatoonModel, default_thresholds
from platoonlab.gcs.replay import Played, Recording, ReplaySource, load
from platoonlab.gcs.server import GcsServer
from platoonlab.gcs.source import Command
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.launch import Platform

pytestmark = [pytest.mark.slow, pytest.mark.process]

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
TIME_SCALE = 2.0  # platform seconds per wall-clock second
POLL = 0.05  # between two reads of the page's snapshot [s, wall clock]
SET_GAINS = msgs.constant("GcsCommand", "SET_GAINS")
# The live side may lack messages it has already stamped. The bus stamps a message on
# arrival (its rx_ns, the stamp the GCS's recorder writes into the bag), then checks its
# MAC, decodes and records it, and only then feeds the backend's reducer; a snapshot taken
# in between shows the platoon without it, while the replay at that stamp has it. On the
# shared 2-core host a Zenoh thread may wait this long for the GIL [s, wall clock]. Only
# then may a vehicle's view equal the replay at an earlier cut-off inside this window.
LAG = 0.25  # [s]
EXACT_SHARE = 0.5  # at least this share of the live snapshots equal the replay at their stamp


@dataclass
class Run:
    config: Config
    bag: Path
    live: list[dict[str, Any]]  # the page's snapshots, oldest first


class FakeClock:
    """The replay's monotonic clock; it never moves (the test seeks)."""

    def __call__(self) -> float:
        return 0.0


def _config(tmp: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    text += f"\n[runtime]\ntime_scale = {TIME_SCALE}\n"
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _read(server: GcsServer) -> dict[str, Any]:
    """The page's snapshot, as the server sends it."""
    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10.0)
    try:
        conn.request("GET", "/api/snapshot", headers={"X-GCS-Token": server.token})
        res = conn.getresponse()
        body = res.read()
    finally:
        conn.close()
    assert res.status == 200, body
    data: dict[str, Any] = json.loads(body)
    return data


def _record_until(
    server: GcsServer, platform: Platform, into: list[dict[str, Any]], ready: Any, wall: float
) -> bool:
    """Read snapshots into ``into`` until ``ready(snapshot)`` or ``wall`` seconds passed."""
    end = time.monotonic() + wall
    while time.monotonic() < end:
        platform.check()
        snap = _read(server)
        into.append(snap)
        if ready(snap):
            return True
        time.sleep(POLL)
    return False


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    tmp = tmp_path_factory.mktemp("live_replay")
    path = _config(tmp)
    bag = tmp / "bag"
    live: list[dict[str, Any]] = []
    with Platform(path, bag=bag) as platform, serve_backend(platform.backend, port=0) as server:
        platform.start()
        # through the leader's step (examples/paper_tpf.toml: at t = 5 s) to t = 12 s
        assert _record_until(server, platform, live, lambda s: s["t"] > 12.0, 60.0), live[-1]
        # a signed gain change the vehicles refuse themselves: vehicle 3's status alarms
        platform.bus.send(
            keys.gcs_command(platform.config.runtime.platoon_id),
            "GcsCommand",
            command=SET_GAINS,
            target=3,
            t0_ns=0,
            gains_json='{"kp": 1e300}',
        )
        alarmed = _record_until(
            server, platform, live, lambda s: any(a["kind"] == "vehicle" for a in s["alarms"]), 20.0
        )
        assert alarmed, live[-1]["alarms"]
        platform.backend.command("estop")
        at_rest = _record_until(
            server,
            platform,
            live,
            lambda s: all(v["mode"] == "estop" and abs(v["v"]) < 0.02 for v in s["vehicles"]),
            30.0,
        )
        assert at_rest, live[-1]["vehicles"]
        platform.stop()
    return Run(load_config(path), bag, live)


def _per_vehicle(snap: dict[str, Any], i: int) -> dict[str, Any]:
    """What the page shows about vehicle ``i``: its row, its incoming links and the alarms
    about it ("vehicle i: ..." and "link s→i: ...", see Snapshot.alarms)."""
    return {
        "vehicle": snap["vehicles"][i],
        "links": [ln for ln in snap["links"] if ln["receiver"] == i],
        "alarms": [
            a
            for a in snap["alarms"]
            if a["text"].startswith(f"vehicle {i}:") or f"→{i}:" in a["text"]
        ],
    }


def _shown(snap: dict[str, Any]) -> dict[str, Any]:
    """Everything of a snapshot but what only one side has (source, replay state, gains)."""
    return {k: v for k, v in snap.items() if k not in ("source", "replay", "gains")}


GROUPS = {
    "state": ("t", "p", "v", "a", "u"),
    "cmd": ("gap", "spacing_error"),
    "heartbeat": ("alive", "heartbeat_age", "started", "recording"),
    "status": ("alarm", "controller_missed", "lowlevel_missed"),
    "links": ("dropped",),
}
"""The fields of a vehicle's row read from each topic (gcs.platoon's module docstring)."""


def _group(view: dict[str, Any], topic: str) -> Any:
    fields = [view["vehicle"][k] for k in GROUPS[topic]]
    return (fields, view["links"]) if topic == "links" else fields


def _without(
    config: Config, messages: Sequence[Played], upto: int, dropped: set[int], now_ns: int
) -> dict[str, Any]:
    """The page's snapshot of the first ``upto`` recorded messages but the ``dropped``
    ones (indices), at ``now_ns``."""
    model = PlatoonModel.of(config)
    for k, p in enumerate(messages[:upto]):
        if k not in dropped:
            model.feed(p.topic, p.vehicle, p.msg, p.stamp_ns)
    out: dict[str, Any] = json.loads(json.dumps(model.snapshot(now_ns).to_dict()))
    return out


def _lacking(
    config: Config, recording: Recording, i: int, now_ns: int, want: dict[str, Any]
) -> float | None:
    """How late (the largest stamp-to-``now_ns`` age [s]) the messages were that the live
    view of vehicle ``i`` lacked, if dropping, per topic, its newest ones stamped within
    LAG before ``now_ns`` gives exactly ``want``; None if no such choice does.

    Per topic: the bus delivers each subscription in order, but two topics' messages may
    be fed in another order than they were stamped; each group of fields comes from one
    topic, so the choice is made topic by topic and then the whole view is checked."""
    stamps = [p.stamp_ns for p in recording.messages]
    upto = bisect.bisect_right(stamps, now_ns)
    first = bisect.bisect_right(stamps, now_ns - round(LAG * 1e9))
    dropped: set[int] = set()
    for topic in GROUPS:
        recent = [
            k
            for k in range(upto - 1, first - 1, -1)
            if recording.messages[k].vehicle == i and recording.messages[k].topic == topic
        ]
        for j in range(len(recent) + 1):
            view = _per_vehicle(
                _without(config, recording.messages, upto, dropped | set(recent[:j]), now_ns), i
            )
            if _group(view, topic) == _group(want, topic):
                dropped |= set(recent[:j])
                break
        else:
            return None
    view = _per_vehicle(_without(config, recording.messages, upto, dropped, now_ns), i)
    if view != want:
        return None
    return max(((now_ns - stamps[k]) * 1e-9 for k in dropped), default=0.0)


def _replay(run: Run) -> tuple[Recording, ReplaySource]:
    recording = load(run.bag)
    source = ReplaySource(
        recording,
        lengths=[v.length for v in run.config.vehicles],
        heartbeat_timeout=run.config.runtime.heartbeat_timeout,
        thresholds=default_thresholds(run.config),
        clock=FakeClock(),
    )
    source.command(Command("pause"))
    return recording, source


def test_the_live_page_saw_the_run_move_alarm_and_stop(run: Run) -> None:
    modes = {v["mode"] for s in run.live for v in s["vehicles"]}
    assert {"leader", "cacc", "estop"} <= modes
    assert max(s["vehicles"][0]["v"] for s in run.live) > 0.5  # 0.1 m/s^2 from t = 5 s
    assert any(a["kind"] == "vehicle" for s in run.live for a in s["alarms"])
    assert all(len(s["links"]) == 5 for s in run.live[-10:])  # MPF r = 2, 4 vehicles
    assert len(run.live) > 50


def test_the_replay_of_the_bag_shows_what_the_live_page_showed(run: Run) -> None:
    recording, source = _replay(run)
    n = run.config.n
    exact = 0
    covered = {"vehicle alarm": 0, "estop": 0}  # compared snapshots that show these
    late: list[tuple[int, int, float]] = []  # (snapshot, vehicle, lag of the cut-off [s])
    compared = 0
    for j, live in enumerate(run.live):
        now = int(live["stamp_ns"])
        position = (now - recording.start_ns) * 1e-9
        if not 0.0 <= position <= recording.duration:
            continue
        compared += 1
        covered["vehicle alarm"] += any(a["kind"] == "vehicle" for a in live["alarms"])
        covered["estop"] += any(v["mode"] == "estop" for v in live["vehicles"])
        source.command(Command("seek", value=position))
        replay = json.loads(json.dumps(source.snapshot().to_dict()))
        assert replay["stamp_ns"] == now
        if _shown(replay) == _shown(live):
            exact += 1
            continue
        # The live side saw fewer messages (see LAG): each vehicle's view as the replay's
        # without some of the newest messages, evaluated at the same wall-clock time.
        for i in range(n):
            want = _per_vehicle(live, i)
            if _per_vehicle(replay, i) == want:
                continue
            lag = _lacking(run.config, recording, i, now, want)
            assert lag is not None, (
                f"snapshot {j} (t = {live['t']:.2f} s), vehicle {i}: the live page showed"
                f" {want}, the replay {_per_vehicle(replay, i)}"
            )
            late.append((j, i, lag))
    lags = [lag for *_, lag in late]
    print(
        f"\n{compared} live snapshots: {exact} equal to the replay at their stamp,"
        f" {len(late)} vehicle views equal to it without messages not yet fed live"
        f" (largest lag {max(lags, default=0.0) * 1e3:.1f} ms); showing {covered}"
    )
    assert compared > 50
    assert min(covered.values()) > 0
    assert exact >= EXACT_SHARE * compared
