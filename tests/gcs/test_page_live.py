"""The page in a real browser (Debian's chromium) against a launched platoon.

One platoon (the paper's config, ``[runtime] time_scale = 1.5``: four vehicle processes over
Zenoh, recording a bag) serves the whole module; the tests run in order: start from the
page, numbers change, a second page sees the same data, a bad gain changes nothing, a good
one is sent, the page reconnects, e-stop stops the vehicles, a SIGKILLed vehicle shows as
lost with stale links, the vehicles' own recordings confirm the e-stop, and the recorded
run replays in the page.
"""

from __future__ import annotations

import json
import math
import signal
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest

from platoonlab.gcs.live import serve_backend
from platoonlab.gcs.replay import ReplaySource, load
from platoonlab.gcs.server import GcsServer
from platoonlab.io import bags, msgs
from platoonlab.runtime import keys
from platoonlab.runtime.launch import Platform

from .conftest import ARTIFACTS, CHROMIUM, CHROMIUM_ARGS, FIRST_START, WAIT, until

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
# Platform seconds per wall-clock second: 3 overloaded 2 cores (4 vehicles at 150 Hz each).
TIME_SCALE = 1.5
SET_GAINS = msgs.constant("GcsCommand", "SET_GAINS")


@dataclass
class Live:
    platform: Platform
    server: GcsServer
    bag: Path
    stopped: bool = False
    killed: tuple[int, ...] = ()  # vehicles the tests SIGKILLed

    def stop(self) -> None:
        if not self.stopped:
            result = self.platform.stop()
            assert not result.killed, result  # every survivor exited by itself on SIGINT
            for i, rc in enumerate(result.returncodes):
                assert rc == (-signal.SIGKILL if i in self.killed else 0), result
            self.stopped = True


def fast_config(tmp: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    line = f"time_scale = {TIME_SCALE}\n"
    if "\n[runtime]\n" in text:
        text = text.replace("\n[runtime]\n", "\n[runtime]\n" + line, 1)
    else:
        text += "\n[runtime]\n" + line
    path = tmp / "paper_fast.toml"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory, browser: Any) -> Iterator[Live]:
    tmp = tmp_path_factory.mktemp("live")
    bag = tmp / "run"
    with (
        Platform(fast_config(tmp), bag=bag) as platform,
        serve_backend(platform.backend, port=0) as server,
    ):
        assert platform.backend.wait_alive(60.0), "vehicles did not come up"
        yield Live(platform, server, bag)


@pytest.fixture(scope="module")
def page(live: Live, browser: Any) -> Iterator[Any]:
    p = browser.new_page(viewport={"width": 1400, "height": 1050})
    p.goto(live.server.url)
    until(p, "window.gcs.snapshot !== null")
    yield p
    p.close()


def _recorded(root: Path, topics: set[str]) -> list[bags.BagMessage]:
    """The messages of the closed segments of a recording so far (none yet: empty)."""
    if not bags.segments(root):
        return []
    return list(bags.read(root, topics=topics))


def snapshot(page: Any) -> dict[str, Any]:
    data: dict[str, Any] = page.evaluate("window.gcs.snapshot")
    return data


def test_the_page_loads_with_every_vehicle(page: Any, live: Live) -> None:
    assert page.title() == "platoonlab GCS"
    assert page.inner_text("#conn") == "connected"
    assert page.locator("#vehicles tbody tr").count() == live.platform.config.n
    assert snapshot(page)["source"] == "live"


def test_start_from_the_page_and_the_numbers_change(page: Any, live: Live) -> None:
    page.click("#start")
    until(page, "window.gcs.snapshot.started")
    p0 = snapshot(page)["vehicles"][0]["p"]
    # the leader accelerates from t = 5 s (examples/paper_tpf.toml, first segment)
    until(page, f"window.gcs.snapshot.vehicles[0].p > {p0} + 0.5")
    snap = snapshot(page)
    assert snap["t"] > 5.0
    assert all(v["v"] > 0.0 for v in snap["vehicles"])
    shown = page.evaluate(  # one evaluation: the table is drawn from the same snapshot
        "[window.gcs.snapshot.vehicles[0].p,"
        " document.querySelector('#vehicles tr[data-index=\"0\"] td.p').textContent]"
    )
    assert float(shown[1]) == pytest.approx(shown[0], abs=0.005)  # the table shows p [m]
    assert page.locator("#links tbody tr[data-link]").count() == 5  # MPF r = 2, 4 vehicles


def test_a_second_page_sees_the_same_data(page: Any, live: Live, browser: Any) -> None:
    # A second operator's browser, its own process and window: a second page in the same
    # browser would be behind the first, and a page behind another gets no animation
    # frames and, under load, falls behind on its WebSocket too.
    second = browser.browser_type.launch(
        executable_path=str(CHROMIUM), args=CHROMIUM_ARGS, timeout=FIRST_START * 1000
    )
    try:
        other = second.new_page()
        other.goto(live.server.url)
        until(other, "window.gcs.received.length >= 5")
        # A busy browser is sent only the newest push (the server conflates), so the two
        # pages' seqs are sparse under load: poll until they share some.
        deadline = time.monotonic() + WAIT / 1000
        while True:
            mine = {r["seq"]: r["snapshot"] for r in page.evaluate("window.gcs.received")}
            theirs = {r["seq"]: r["snapshot"] for r in other.evaluate("window.gcs.received")}
            common = sorted(set(mine) & set(theirs))
            if common or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        assert common, (
            f"the two pages received no snapshot in common: {sorted(mine)} {sorted(theirs)}"
        )
        diff = [(k, mine[k], theirs[k]) for k in common if mine[k] != theirs[k]]
        assert not diff, diff[:1]
        until(other, "document.getElementById('clients').textContent === '2 browsers'")
    finally:
        second.close()


def test_a_bad_gain_shows_an_error_and_changes_nothing(page: Any, live: Live) -> None:
    before = [g.model_dump() for g in live.platform.backend.gains]
    page.fill("#gain-kp", "-0.1")
    page.click("#gains-send")
    message = page.locator("#message.error")
    message.wait_for(timeout=WAIT)
    assert message.inner_text() == "controller.kp: must be > 0, got -0.1"
    assert page.locator("#gain-kp.bad").count() == 1
    page.fill("#gain-kp", "lots")
    page.click("#gains-send")
    until(page, "document.getElementById('message').textContent.includes('lots')")
    assert page.inner_text("#message") == "gains.kp: not a number, got 'lots'"
    for kp, kv, ka, error in (
        ("1e300", "0.61", "0.41", "controller.kp: must be <= 10 at run time, got 1e+300"),
        ("Infinity", "0.61", "0.41", "controller.kp: must be finite, got inf"),
        (
            "10",
            "0",
            "0",
            "gains: with kp = 10, kv = 0, ka = 0 on every vehicle the platoon is not internally"
            " stable (exact analysis at delay 0.05 s: 6 roots in the right half-plane);"
            " nothing sent",
        ),
    ):
        page.fill("#gain-kp", kp)
        page.fill("#gain-kv", kv)
        page.fill("#gain-ka", ka)
        page.click("#gains-send")
        until(page, f"document.getElementById('message').textContent === {json.dumps(error)}")
        assert page.locator("#message.error").count() == 1
    page.fill("#gain-kv", "0.61")
    page.fill("#gain-ka", "0.41")
    assert [g.model_dump() for g in live.platform.backend.gains] == before
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "gcs.png"), full_page=True)


def test_a_good_gain_is_sent(page: Any, live: Live) -> None:
    page.fill("#gain-kp", "0.12")
    page.select_option("#gain-target", "3")
    page.click("#gains-send")
    page.locator("#message.ok").wait_for(timeout=WAIT)
    # the form sends all its fields: kp edited, kv and ka as they were
    assert page.inner_text("#message") == "gains kp = 0.12, kv = 0.61, ka = 0.41 sent to vehicle 3"
    gains = live.platform.backend.gains
    assert gains[3].kp == 0.12  # type: ignore[attr-defined]
    assert gains[2].kp == 0.1  # type: ignore[attr-defined]  # table two_pf_parameters


def test_a_forged_beacon_is_dropped_and_counted_on_the_page(page: Any, live: Live) -> None:
    key = keys.vehicle("platoon", 0, "state")
    forged = msgs.encode(
        msgs.make(
            "VehicleState",
            vehicle=0,
            seq=2**62,
            stamp_ns=0,
            t=0.0,
            p=-100.0,
            v=0.0,
            a=0.0,
            u=0.0,
            gap=math.nan,
            mode=1,
        )
    )
    live.platform.bus.publish_raw(key, forged, seq=2**62, attached=bytes(40))  # no valid MAC
    # vehicles 1 and 2 listen to the leader (MPF, r = 2) and report drops in LinkStats (1 Hz)
    until(page, "[1, 2].every(i => window.gcs.snapshot.vehicles[i].dropped >= 1)")
    assert page.inner_text('#vehicles tr[data-index="1"] td.dropped') != "0"
    assert snapshot(page)["vehicles"][0]["p"] > -100.0  # the forged position was not used


def test_the_page_reconnects_by_itself(page: Any) -> None:
    page.evaluate("window.gcs.ws.close()")
    until(page, "window.gcs.connections >= 2")
    t = snapshot(page)["t"]
    until(page, f"window.gcs.snapshot.t > {t}")
    assert page.inner_text("#conn") == "connected"


def test_estop_from_the_page_stops_every_vehicle(page: Any, live: Live) -> None:
    page.click("#estop")
    until(page, "window.gcs.snapshot.vehicles.every(v => v.mode === 'estop')")
    assert page.inner_text("#message") == "estop sent to every vehicle"
    # the vehicles' own state, as they publish it: stopped (estop_decel 3 m/s^2 from < 2 m/s)
    backend = live.platform.backend
    until(page, "window.gcs.snapshot.vehicles.every(v => Math.abs(v.v) < 0.01)")
    snap = backend.snapshot()
    assert all(v.mode == "estop" for v in snap.vehicles)
    assert all(abs(v.v) < 0.01 for v in snap.vehicles)


def test_a_killed_vehicle_is_noticed_and_its_links_go_stale(page: Any, live: Live) -> None:
    victim = 2
    # its e-stopped standstill reaches a closed bag segment first ([runtime] bag_segment),
    # so that the recordings test below finds it after the SIGKILL
    own = {f"/platoon/platoon/vehicle/{victim}/state"}
    estop = msgs.constant("VehicleState", "MODE_ESTOP")
    deadline = time.monotonic() + 20.0

    def stopped(m: bags.BagMessage) -> bool:
        st = m.decode()
        return bool(st.mode == estop and abs(st.v) < 0.01)

    while not any(stopped(m) for m in _recorded(live.bag / f"vehicle{victim}", own)):
        assert time.monotonic() < deadline, "no e-stopped standstill in a closed segment"
        time.sleep(0.2)
    live.platform.procs[victim].send_signal(signal.SIGKILL)
    live.killed = (victim,)
    until(page, f"window.gcs.snapshot.vehicles[{victim}].mode === 'lost'")
    # vehicle 3 hears vehicles 1 and 2 (MPF, r = 2): its link from 2 goes stale after
    # comms.timeout; the GCS hears no heartbeat from 2 (runtime.heartbeat_timeout)
    until(
        page, "window.gcs.snapshot.links.some(l => l.sender === 2 && l.receiver === 3 && l.stale)"
    )
    kinds = page.locator("#alarms li.alarm").evaluate_all("els => els.map(e => e.dataset.kind)")
    assert "lost" in kinds
    assert "stale-link" in kinds
    assert page.locator('#links tr[data-link="2-3"]').inner_text().endswith("STALE")
    assert page.locator('#vehicles tr[data-index="2"].lost').count() == 1
    # the snapshot's labels, printed as the mode names
    assert page.locator('#vehicles tr[data-index="2"] .mode').inner_text() == "LOST"
    modes = [v["mode"] for v in snapshot(page)["vehicles"]]
    assert modes == ["estop", "estop", "lost", "estop"]
    page.screenshot(path=str(ARTIFACTS / "gcs-lost.png"), full_page=True)


def test_the_vehicles_own_recordings_confirm_the_estop_and_the_gains(live: Live) -> None:
    live.stop()
    runs = bags.recordings(live.bag)
    estop = msgs.constant("VehicleState", "MODE_ESTOP")
    for i in range(live.platform.config.n):
        own = f"/platoon/platoon/vehicle/{i}/state"
        states = [m.decode() for m in bags.read(runs[f"vehicle{i}"], topics={own})]
        assert states, f"vehicle {i} recorded no state"
        last = states[-1]
        assert last.mode == estop
        assert abs(last.v) < 0.01
        # every SET_GAINS a vehicle received: only the good one, only for vehicle 3
        gains = [
            json.loads(c.gains_json)
            for m in bags.read(runs[f"vehicle{i}"], topics={"/platoon/platoon/gcs/command"})
            if (c := m.decode()).command == SET_GAINS
        ]
        assert gains == [{"kp": 0.12, "kv": 0.61, "ka": 0.41}], f"vehicle {i}: {gains}"
    assert math.isfinite(states[-1].p)


def test_vehicles_whose_processes_ended_show_as_lost(page: Any, live: Live) -> None:
    live.stop()  # every vehicle process exits: no more heartbeats
    until(page, "window.gcs.snapshot.vehicles.every(v => v.mode === 'lost' && !v.alive)")
    assert page.locator('#alarms li[data-kind="lost"]').count() == live.platform.config.n
    assert page.locator("#vehicles tbody tr.lost").count() == live.platform.config.n


def test_replay_shows_the_recorded_run(live: Live, browser: Any) -> None:
    live.stop()
    config = live.platform.config
    source = ReplaySource(load(live.bag), lengths=[v.length for v in config.vehicles], speed=5.0)
    with GcsServer(source, port=0) as server:
        page = browser.new_page(viewport={"width": 1400, "height": 1050})
        try:
            page.goto(server.url)
            until(page, "window.gcs.snapshot !== null")
            assert page.locator("#vehicles tbody tr").count() == config.n
            assert page.locator("#estop").is_hidden()  # no live commands in a replay
            duration = source.recording.duration
            slider = page.locator("#replay-pos")  # dragged to the end
            slider.evaluate(
                f"(el) => {{ el.value = {duration}; el.dispatchEvent(new Event('change')); }}"
            )
            until(page, "window.gcs.snapshot.replay.ended")
            # at the end of the run: every vehicle e-stopped but the SIGKILLed one, lost
            expected = ["lost" if i in live.killed else "estop" for i in range(config.n)]
            modes = "window.gcs.snapshot.vehicles.map(v => v.mode).join()"
            until(page, f"{modes} === '{','.join(expected)}'")
            shown = snapshot(page)["vehicles"]
            runs = bags.recordings(live.bag)
            for i, v in enumerate(shown):
                if i in live.killed:
                    continue  # others received beacons it sent after its last closed segment
                own = f"/platoon/platoon/vehicle/{i}/state"
                last = [m.decode() for m in bags.read(runs[f"vehicle{i}"], topics={own})][-1]
                assert v["p"] == pytest.approx(last.p)
            page.screenshot(path=str(ARTIFACTS / "gcs-replay-launched.png"), full_page=True)
        finally:
            page.close()
