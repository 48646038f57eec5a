"""``platoonlab gcs --replay``: the closed-form recorded platoon in a real browser."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

import pytest

from platoonlab.gcs.replay import ReplaySource, load
from platoonlab.gcs.server import GcsServer
from platoonlab.gcs.snapshot import Thresholds

from .conftest import ARTIFACTS, SyntheticRun, until


@pytest.fixture
def replay_page(synthetic_run: SyntheticRun, browser: Any) -> Iterator[Any]:
    source = ReplaySource(load(synthetic_run.path), lengths=[synthetic_run.length] * 3, speed=0.5)
    with GcsServer(source, port=0) as server:
        page = browser.new_page(viewport={"width": 1400, "height": 1050})
        page.goto(server.url)
        until(page, "window.gcs.snapshot && window.gcs.snapshot.t > 0.5")
        yield page
        page.close()


def test_replay_shows_the_recorded_platoon(replay_page: Any, synthetic_run: SyntheticRun) -> None:
    page = replay_page
    assert page.inner_text("#source") == "replay"
    assert page.locator("#start").is_hidden()
    page.click("#replay-toggle")  # pause, so that the page and the snapshot agree
    until(page, "window.gcs.snapshot.replay.paused")
    page.wait_for_timeout(300)
    snap = page.evaluate("window.gcs.snapshot")
    t = snap["t"]
    for i in range(synthetic_run.vehicles):
        # conftest.py: p_i = V t - i (h V + d + length), gap h V + d, spacing error 0
        cell = page.inner_text(f'#vehicles tr[data-index="{i}"] td.p')
        assert float(cell) == pytest.approx(synthetic_run.position(i, t), abs=0.005)
    assert float(page.inner_text('#vehicles tr[data-index="2"] td.gap')) == pytest.approx(
        synthetic_run.gap, abs=0.005
    )
    assert page.inner_text('#vehicles tr[data-index="1"] td.e') == "0.00"
    assert page.locator("#links tbody tr[data-link]").count() == 2
    assert page.inner_text("#alarms") == "none"
    ARTIFACTS.mkdir(exist_ok=True)
    page.screenshot(path=str(ARTIFACTS / "gcs-replay.png"), full_page=True)


def test_pause_and_speed_from_the_page(replay_page: Any) -> None:
    page = replay_page
    page.click("#replay-toggle")
    until(page, "window.gcs.snapshot.replay.paused")
    t = page.evaluate("window.gcs.snapshot.t")
    page.wait_for_timeout(500)
    assert page.evaluate("window.gcs.snapshot.t") == t
    page.select_option("#replay-speed", "2")
    until(page, "window.gcs.snapshot.replay.speed === 2")
    page.click("#replay-toggle")
    until(page, f"window.gcs.snapshot.t > {t} + 0.5")
    assert page.inner_text("#replay-toggle") == "Pause"


def test_gaps_below_the_threshold_raise_alarms_on_the_page(
    synthetic_run: SyntheticRun, browser: Any
) -> None:
    # every recorded gap is h V + d = 2.16 m; an alarm threshold of 3 m flags both followers
    source = ReplaySource(load(synthetic_run.path), thresholds=Thresholds(gap_min=3.0))
    with GcsServer(source, port=0) as server:
        page = browser.new_page()
        try:
            page.goto(server.url)
            alarms = page.locator('#alarms li[data-kind="gap"]')
            until(page, "document.querySelectorAll('#alarms li[data-kind=gap]').length === 2")
            assert alarms.nth(0).inner_text() == "vehicle 1: gap 2.16 m < 3.00 m"
        finally:
            page.close()


def test_the_page_reconnects_when_the_server_comes_back(
    synthetic_run: SyntheticRun, browser: Any
) -> None:
    source = ReplaySource(load(synthetic_run.path))
    server = GcsServer(source, port=0).start()
    page = browser.new_page()
    try:
        page.goto(server.url)
        until(page, "window.gcs.snapshot !== null")
        server.stop()  # the connection is lost
        until(page, "document.body.dataset.connected === '0'")
        assert page.inner_text("#conn") == "reconnecting…"
        # back, same address and token (a page keeps its token until it is closed)
        server = GcsServer(source, port=server.port, token=server.token).start()
        until(page, "window.gcs.connections === 2")
        t = page.evaluate("window.gcs.snapshot.t")
        until(page, f"window.gcs.snapshot.t > {t}")  # data flows
        assert page.inner_text("#conn") == "connected"
    finally:
        page.close()
        server.stop()


def test_the_command_line_serves_the_replay(synthetic_run: SyntheticRun, browser: Any) -> None:
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "platoonlab",
            "gcs",
            "--replay",
            str(synthetic_run.path),
            "--port",
            "0",
            "--duration",
            "30",
        ],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    try:
        assert proc.stdout is not None
        url = None
        for line in proc.stdout:
            found = re.match(r"GCS page: (http://127\.0\.0\.1:\d+/#token=[\w-]{43})$", line.strip())
            if found:
                url = found.group(1)
                break
        assert url is not None, "no 'GCS page: URL' line"
        page = browser.new_page()
        try:
            page.goto(url)
            until(page, "window.gcs.snapshot && window.gcs.snapshot.t > 0")
            assert page.locator("#vehicles tbody tr").count() == synthetic_run.vehicles
        finally:
            page.close()
    finally:
        proc.terminate()
        assert proc.wait(timeout=20) == 0


def test_the_page_needs_the_printed_url_and_keeps_the_token_off_the_address_bar(
    synthetic_run: SyntheticRun, browser: Any
) -> None:
    source = ReplaySource(load(synthetic_run.path), speed=0.5)
    with GcsServer(source, port=0) as server:
        bare = browser.new_page()
        try:  # opened without its token: no data, and the page says why
            bare.goto(f"{server.base_url}/")
            until(bare, "document.getElementById('message').textContent.startsWith('credential:')")
            assert bare.evaluate("window.gcs.snapshot") is None
            assert bare.inner_text("#conn") != "connected"
        finally:
            bare.close()
        page = browser.new_page()
        try:
            page.goto(server.url)
            until(page, "window.gcs.snapshot !== null")
            assert server.token not in page.url  # not left in the address bar nor history
            page.reload()  # the tab kept it
            until(page, "window.gcs.snapshot !== null")
            page.click("#replay-toggle")  # a command, with the token
            until(page, "window.gcs.snapshot.replay.paused")
        finally:
            page.close()


def test_a_cross_site_page_in_the_same_browser_cannot_command_the_gcs(
    synthetic_run: SyntheticRun, browser: Any
) -> None:
    source = ReplaySource(load(synthetic_run.path))
    # another origin (another port) open in the operator's browser, as any web page is
    with GcsServer(source, port=0) as gcs, GcsServer(source, port=0) as other:
        evil = browser.new_page()
        try:
            evil.goto(f"{other.base_url}/")
            statuses = evil.evaluate(
                """async (target) => {
                  const body = JSON.stringify({command: "pause"});
                  const opaque = await fetch(target + "/api/command", {method: "POST",
                    mode: "no-cors", headers: {"Content-Type": "text/plain"}, body});
                  let cors = "refused";
                  try {
                    await fetch(target + "/api/command", {method: "POST", body,
                      headers: {"Content-Type": "application/json", "X-GCS-Token": "guess"}});
                    cors = "answered";
                  } catch (err) { /* no CORS preflight is ever granted */ }
                  return [opaque.type, cors];
                }""",
                gcs.base_url,
            )
            assert statuses == ["opaque", "refused"]
            assert source.state()["paused"] is False  # nothing reached the replay
        finally:
            evil.close()
