"""The web app over a replayed bag, through Starlette's test client (no browser)."""

from __future__ import annotations

import re
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from platoonlab.gcs.access import Access
from platoonlab.gcs.app import create_app
from platoonlab.gcs.replay import ReplaySource, load

from .conftest import SyntheticRun


@pytest.fixture
def client(synthetic_run: SyntheticRun) -> Iterator[TestClient]:
    source = ReplaySource(load(synthetic_run.path), speed=10.0)
    access = Access.for_bind("127.0.0.1", 8765)
    app = create_app(source, access=access, rate=50.0)
    headers = {"X-GCS-Token": access.token}
    with TestClient(app, base_url="http://127.0.0.1:8765", headers=headers) as c:
        yield c


def test_the_page_and_its_files_are_served_from_the_package(client: TestClient) -> None:
    page = client.get("/")
    assert page.status_code == 200
    assert "/static/gcs.js" in page.text
    for name in ("index.html", "gcs.js", "gcs.css"):
        res = client.get(f"/static/{name}")
        assert res.status_code == 200
        assert not re.search(r"https?://", res.text), f"{name} loads something from the web"


def test_a_websocket_gets_hello_then_snapshots(client: TestClient) -> None:
    with client.websocket_connect("ws://127.0.0.1:8765/ws") as ws:
        hello = ws.receive_json()
        assert hello["type"] == "hello"
        assert hello["commands"] == ["pause", "resume", "seek", "speed"]
        first = ws.receive_json()
        later = [ws.receive_json() for _ in range(5)][-1]
    assert first["type"] == later["type"] == "snapshot"
    assert later["snapshot"]["source"] == "replay"
    assert len(later["snapshot"]["vehicles"]) == 3
    assert later["snapshot"]["t"] > first["snapshot"]["t"]  # replaying at 10x


def test_a_command_the_source_does_not_take_is_a_400_with_one_line(client: TestClient) -> None:
    res = client.post("/api/command", json={"command": "estop"})
    assert res.status_code == 400
    assert res.json() == {"ok": False, "error": "estop: not available from this source"}
    bad = client.post("/api/command", json={"command": "speed", "value": 1e9})
    assert bad.status_code == 400
    assert bad.json()["error"].startswith("value: replay speed must be in")
    json_type = {"Content-Type": "application/json"}
    assert client.post("/api/command", content=b"{", headers=json_type).status_code == 400


def test_a_good_command_answers_ok(client: TestClient) -> None:
    res = client.post("/api/command", json={"command": "pause"})
    assert res.json()["ok"]
    t = client.get("/api/snapshot").json()["t"]
    assert client.get("/api/snapshot").json()["t"] == t
