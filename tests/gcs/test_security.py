"""The GCS web side under attack (issue 13, items 1, 2, 7 and 8), against real processes.

Two real ``platoonlab gcs`` processes on 127.0.0.1, with their logs captured:

- a replay of the closed-form recorded run (``--replay``): pause, speed and seek change its
  state, so they are protected like live commands;
- a live GCS attached (``--attach``) to a platoon with a known ``[runtime] key`` whose only
  "vehicle" is this test's own Zenoh session at vehicle 0's endpoint: it receives every
  command the GCS signs (verified with the key), so a test can tell what reached the bus.

Nothing here asserts on wall-clock time: every wait polls for a state with a generous
deadline; a server that reads a whole body before answering is caught by the answer
arriving while most of the body was never sent.
"""

from __future__ import annotations

import contextlib
import http.client
import json
import os
import queue
import secrets
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from websockets.exceptions import InvalidStatus
from websockets.sync.client import ClientConnection, connect

from platoonlab.analysis.interconnection import build
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import load_config
from platoonlab.gcs.app import MAX_CLIENTS
from platoonlab.gcs.body import MAX_BODY
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.launch import free_port

from .conftest import SyntheticRun

pytestmark = pytest.mark.process

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
DEADLINE = 120.0  # longest wait for a process or a message [s]; the machine may be loaded
SET_GAINS = msgs.constant("GcsCommand", "SET_GAINS")
STOP = msgs.constant("GcsCommand", "STOP")
ESTOP = msgs.constant("GcsCommand", "ESTOP")
PROTOCOLS = ["platoonlab.gcs"]


@dataclass
class Gcs:
    """One running ``platoonlab gcs`` process: its port and token, its captured output."""

    proc: subprocess.Popen[str]
    port: int
    token: str
    stdout: list[str]
    stderr: Path

    @property
    def origin(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def headers(self, **extra: str) -> dict[str, str]:
        return {"X-GCS-Token": self.token, "Content-Type": "application/json", **extra}

    def stop(self) -> str:
        """Stop the process (SIGTERM, as the CLI documents) and return all it wrote."""
        if self.proc.poll() is None:
            self.proc.terminate()
            assert self.proc.wait(timeout=DEADLINE) == 0
        return "".join(self.stdout) + self.stderr.read_text(encoding="utf-8")


def start_gcs(argv: list[str], tmp: Path) -> Gcs:
    err = tmp / "stderr.txt"
    proc = subprocess.Popen(
        [sys.executable, "-m", "platoonlab", "gcs", *argv, "--port", "0", "--duration", "900"],
        stdout=subprocess.PIPE,
        stderr=err.open("w", encoding="utf-8"),
        text=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    lines: queue.Queue[str] = queue.Queue()
    out: list[str] = []

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            out.append(line)
            lines.put(line)

    threading.Thread(target=pump, daemon=True).start()
    end = time.monotonic() + DEADLINE
    while True:
        assert proc.poll() is None, err.read_text(encoding="utf-8")
        try:
            line = lines.get(timeout=max(0.1, end - time.monotonic()))
        except queue.Empty:
            proc.kill()
            pytest.fail("no 'GCS page:' line")
        if line.startswith("GCS page: "):
            url = line.split()[-1]
            base, _, token = url.partition("/#token=")
            return Gcs(proc, int(base.rsplit(":", 1)[1]), token, out, err)


def request(
    gcs: Gcs,
    method: str,
    path: str,
    body: bytes | None = None,
    headers: dict[str, str] | None = None,
) -> tuple[int, Any]:
    """One HTTP request; the status and the JSON (or text) answer."""
    conn = http.client.HTTPConnection("127.0.0.1", gcs.port, timeout=DEADLINE)
    try:
        conn.request(method, path, body=body, headers=headers or {})
        res = conn.getresponse()
        data = res.read()
    finally:
        conn.close()
    try:
        return res.status, json.loads(data)
    except ValueError:
        return res.status, data.decode("utf-8", "replace")


def command(gcs: Gcs, payload: Any, **headers: str) -> tuple[int, Any]:
    raw = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
    return request(gcs, "POST", "/api/command", raw, gcs.headers(**headers))


def websocket(gcs: Gcs, token: str | None = None, **kwargs: Any) -> ClientConnection:
    protocols = [*PROTOCOLS, f"platoonlab.token.{gcs.token if token is None else token}"]
    return connect(
        f"ws://127.0.0.1:{gcs.port}/ws",
        subprotocols=protocols,  # type: ignore[arg-type]
        open_timeout=DEADLINE,
        **kwargs,
    )


def refused_websocket(gcs: Gcs, **kwargs: Any) -> int:
    """The HTTP status a refused WebSocket handshake got."""
    with pytest.raises(InvalidStatus) as err:
        websocket(gcs, **kwargs).close()
    return int(err.value.response.status_code)


def poll(what: str, check: Any) -> Any:
    end = time.monotonic() + DEADLINE
    while time.monotonic() < end:
        value = check()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"timed out waiting for {what}")


# ---------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def replay(synthetic_run: SyntheticRun, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Gcs]:
    gcs = start_gcs(["--replay", str(synthetic_run.path)], tmp_path_factory.mktemp("replay"))
    yield gcs
    gcs.stop()


@dataclass
class Vehicle:
    """This test's Zenoh session at vehicle 0's endpoint: the GCS commands it received."""

    bus: Bus
    received: list[Any] = field(default_factory=list)

    def on_command(self, rec: Received) -> None:
        self.received.append(rec.msg)

    def connect(self, gcs: Gcs) -> None:
        """Wait until the GCS's session reaches this one (STOPs sent until one arrives)."""

        def arrived() -> bool:
            assert command(gcs, {"command": "stop", "target": 3})[0] == 200
            time.sleep(0.2)
            return any(m.command == STOP for m in self.received)

        poll("the GCS's Zenoh session", arrived)

    def mark(self) -> int:
        return len(self.received)

    def sync(self, gcs: Gcs, before: int) -> list[Any]:
        """Every command received since ``before`` (a :meth:`mark`) up to a marker STOP sent
        now (Zenoh keeps their order)."""
        assert command(gcs, {"command": "stop", "target": 3})[0] == 200
        poll("the marker STOP", lambda: any(m.command == STOP for m in self.received[before:]))
        return self.received[before:]


@dataclass
class Live:
    gcs: Gcs
    vehicle: Vehicle
    key: str


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    tmp = tmp_path_factory.mktemp("live")
    key = "k3y-" + secrets.token_hex(24)
    endpoints = [f"tcp/127.0.0.1:{free_port()}" for _ in range(4)]
    config = tmp / "attached.toml"
    config.write_text(
        PAPER.read_text(encoding="utf-8")
        + f"\n[runtime]\nkey = {json.dumps(key)}\nvehicle_listen = {json.dumps(endpoints)}\n",
        encoding="utf-8",
    )
    with Bus([endpoints[0]], [], key.encode()) as bus:
        vehicle = Vehicle(bus)
        bus.subscribe(keys.gcs_command("platoon"), vehicle.on_command)
        gcs = start_gcs([str(config), "--attach"], tmp)
        try:
            vehicle.connect(gcs)
            yield Live(gcs, vehicle, key)
        finally:
            gcs.stop()


# ---------------------------------------------------------------------------- item 1
def test_a_cross_site_text_plain_estop_is_refused_and_nothing_is_sent(live: Live) -> None:
    gcs = live.gcs
    before = live.vehicle.mark()
    # the attack of issue 13: a form or no-cors fetch from another site, with no token
    status, out = request(
        gcs,
        "POST",
        "/api/command",
        b'{"command":"estop"}',
        {"Content-Type": "text/plain", "Origin": "http://evil.example"},
    )
    assert (status, out["ok"]) == (403, False)
    assert out["error"] == "origin: 'http://evil.example' may not use this GCS server"
    # even with the page's own Origin, text/plain without the token is a 401 ...
    plain = {"Content-Type": "text/plain", "Origin": gcs.origin}
    assert request(gcs, "POST", "/api/command", b'{"command":"estop"}', plain)[0] == 401
    # ... and with it, anything but JSON is a 415
    status, out = command(gcs, {"command": "estop"}, **{"Content-Type": "text/plain"})
    assert status == 415
    assert out["error"] == "content-type: must be application/json, got 'text/plain'"
    assert [m.command for m in live.vehicle.sync(gcs, before)] == [STOP]  # no ESTOP on the bus


def test_a_command_without_the_right_token_is_a_401(live: Live, replay: Gcs) -> None:
    before = live.vehicle.mark()
    for gcs, name in ((live.gcs, "estop"), (replay, "pause")):
        body = json.dumps({"command": name}).encode()
        json_only = {"Content-Type": "application/json"}
        wrong = {**json_only, "X-GCS-Token": secrets.token_urlsafe(32)}
        for headers in (json_only, wrong, {**json_only, "X-GCS-Token": ""}):
            status, out = request(gcs, "POST", "/api/command", body, headers)
            assert status == 401, (name, headers)
            assert out["error"].startswith("credential: missing or wrong access token")
        assert request(gcs, "GET", "/api/snapshot", headers=json_only)[0] == 401
    _, snap = request(replay, "GET", "/api/snapshot", headers=replay.headers())
    assert snap["replay"]["paused"] is False  # the refused pause changed nothing
    assert [m.command for m in live.vehicle.sync(live.gcs, before)] == [STOP]


def test_a_websocket_without_the_right_token_is_a_401(replay: Gcs) -> None:
    assert refused_websocket(replay, token="") == 401
    assert refused_websocket(replay, token=secrets.token_urlsafe(32)) == 401
    with pytest.raises(InvalidStatus) as err:  # no token protocol at all
        connect(f"ws://127.0.0.1:{replay.port}/ws", open_timeout=DEADLINE).close()
    assert err.value.response.status_code == 401
    with websocket(replay) as ws:  # the right one, as the page sends it
        assert ws.subprotocol == "platoonlab.gcs"
        assert json.loads(ws.recv(timeout=DEADLINE))["type"] == "hello"


def test_a_foreign_origin_or_host_is_a_403_even_with_the_token(replay: Gcs) -> None:
    # a page of evil.example opening the GCS's WebSocket (cross-site WebSocket hijacking)
    assert refused_websocket(replay, origin="http://evil.example") == 403
    # DNS rebinding: evil.example resolves to 127.0.0.1, the browser sends Host: evil.example
    rebound = {"Host": f"evil.example:{replay.port}"}
    for method, path in (("GET", "/"), ("GET", "/static/gcs.js"), ("GET", "/api/snapshot")):
        status, out = request(replay, method, path, headers=replay.headers(**rebound))
        assert status == 403, path
        assert out["error"] == f"host: 'evil.example:{replay.port}' is not this GCS server"
    status, _ = command(replay, {"command": "pause"}, **rebound)
    assert status == 403
    with (
        socket.create_connection(("127.0.0.1", replay.port), timeout=DEADLINE) as sock,
        pytest.raises(InvalidStatus) as err,
    ):
        connect(
            f"ws://evil.example:{replay.port}/ws",
            sock=sock,
            subprotocols=[*PROTOCOLS, f"platoonlab.token.{replay.token}"],  # type: ignore[list-item]
            open_timeout=DEADLINE,
        )
    assert err.value.response.status_code == 403
    _, snap = request(replay, "GET", "/api/snapshot", headers=replay.headers())
    assert snap["replay"]["paused"] is False


def test_the_page_itself_is_served_without_the_token_and_holds_none(replay: Gcs) -> None:
    for path in ("/", "/static/gcs.js", "/static/gcs.css"):
        status, text = request(replay, "GET", path)
        assert status == 200, path
        assert replay.token not in text
    assert "X-GCS-Token" in request(replay, "GET", "/static/gcs.js")[1]


def test_replay_commands_work_with_the_token(replay: Gcs) -> None:
    status, out = command(replay, {"command": "speed", "value": 2})
    assert (status, out) == (200, {"ok": True, "message": "speed 2x"})
    _, snap = request(replay, "GET", "/api/snapshot", headers=replay.headers())
    assert snap["replay"]["speed"] == 2


# ---------------------------------------------------------------------------- item 2
def _unstable(gains: dict[str, float]) -> bool:
    """The exact verdict on the paper's platoon with ``gains`` on every vehicle."""
    import dataclasses

    config = load_config(PAPER)
    vehicles = tuple(
        dataclasses.replace(v, gains=v.gains.model_copy(update=gains)) for v in config.vehicles
    )
    return not stability(build(dataclasses.replace(config, vehicles=vehicles))).stable


@pytest.mark.parametrize(
    ("body", "error"),
    [
        (
            b'{"command": "set_gains", "gains": {"ka": NaN}}',
            "controller.ka: must be finite, got nan",
        ),
        (
            b'{"command": "set_gains", "gains": {"ka": Infinity}}',
            "controller.ka: must be finite, got inf",
        ),
        (
            b'{"command": "set_gains", "gains": {"kp": 1e999}}',
            "controller.kp: must be finite, got inf",
        ),
        (
            b'{"command": "set_gains", "gains": {"kp": "-inf"}}',
            "controller.kp: must be finite, got -inf",
        ),
        (
            b'{"command": "set_gains", "gains": {"kp": 1e300}}',
            "controller.kp: must be <= 10 at run time, got 1e+300",
        ),
        (
            b'{"command": "set_gains", "target": 2, "gains": {"kv": 10.5}}',
            "controller.kv: must be <= 10 at run time, got 10.5",
        ),
        (
            b'{"command": "set_gains", "gains": {"kp": -0.1}}',
            "controller.kp: must be > 0, got -0.1",
        ),
    ],
)
def test_absurd_gains_are_a_422_with_the_reason_and_nothing_is_sent(
    live: Live, body: bytes, error: str
) -> None:
    before = live.vehicle.mark()
    status, out = command(live.gcs, body)
    assert (status, out) == (422, {"ok": False, "error": error})
    assert [m.command for m in live.vehicle.sync(live.gcs, before)] == [STOP]


def test_gains_that_destabilise_the_platoon_are_refused(live: Live) -> None:
    gains = {"kp": 10.0, "kv": 0.0, "ka": 0.0}  # in range, but no damping
    assert _unstable(gains)  # the exact analysis, independently of the GCS
    before = live.vehicle.mark()
    status, out = command(live.gcs, {"command": "set_gains", "gains": gains})
    assert status == 422
    assert out["error"] == (
        "gains: with kp = 10, kv = 0, ka = 0 on every vehicle the platoon is not internally"
        " stable (exact analysis at delay 0.05 s: 6 roots in the right half-plane); nothing sent"
    )
    assert [m.command for m in live.vehicle.sync(live.gcs, before)] == [STOP]


def test_sane_gains_are_sent_once_signed(live: Live) -> None:
    assert not _unstable({"kp": 0.12})
    before = live.vehicle.mark()
    status, out = command(live.gcs, {"command": "set_gains", "target": 3, "gains": {"kp": 0.12}})
    assert (status, out) == (200, {"ok": True, "message": "gains kp = 0.12 sent to vehicle 3"})
    received = live.vehicle.sync(live.gcs, before)
    assert [(m.command, m.target, json.loads(m.gains_json)) for m in received[:-1]] == [
        (SET_GAINS, 3, {"kp": 0.12})
    ]


# ---------------------------------------------------------------------------- item 7
def test_a_deeply_nested_body_is_refused_without_a_500(replay: Gcs) -> None:
    deep = b"[" * 100_000 + b"]" * 100_000  # larger than the body cap
    status, out = command(replay, deep)
    assert status == 413, out
    assert out["error"] == f"body: larger than {MAX_BODY} bytes"
    under_cap = b'{"command": "pause", "value": ' + b"[" * 10_000 + b"]" * 10_000 + b"}"
    assert len(under_cap) < MAX_BODY
    status, out = command(replay, under_cap)
    assert status == 400, out
    assert out["error"] == "command: JSON nested deeper than 8 levels"
    assert request(replay, "GET", "/api/snapshot", headers=replay.headers())[0] == 200
    log = replay.stderr.read_text(encoding="utf-8")
    assert "RecursionError" not in log
    assert "Traceback" not in log


def _status_line(sock: socket.socket) -> bytes:
    data = b""
    while b"\r\n" not in data:
        chunk = sock.recv(4096)
        if not chunk:
            break
        data += chunk
    return data.split(b"\r\n", 1)[0]


def _head(gcs: Gcs, framing: str) -> bytes:
    return (
        f"POST /api/command HTTP/1.1\r\nHost: 127.0.0.1:{gcs.port}\r\n"
        f"Content-Type: application/json\r\nX-GCS-Token: {gcs.token}\r\n{framing}\r\n\r\n"
    ).encode()


def test_a_64_mb_body_is_refused_before_it_is_read(replay: Gcs) -> None:
    announced = 64 * 2**20
    with socket.create_connection(("127.0.0.1", replay.port), timeout=DEADLINE) as sock:
        # the headers and the first KiB: a server that reads 64 MB first never answers
        sock.sendall(_head(replay, f"Content-Length: {announced}") + b"[" * 1024)
        assert _status_line(sock).startswith(b"HTTP/1.1 413 ")
    with socket.create_connection(("127.0.0.1", replay.port), timeout=DEADLINE) as sock:
        # no length announced: chunks are read only up to the cap, the rest is never sent
        chunk = b"[" * (MAX_BODY + 1)
        sock.sendall(_head(replay, "Transfer-Encoding: chunked") + b"%x\r\n" % len(chunk) + chunk)
        sock.sendall(b"\r\n")
        assert _status_line(sock).startswith(b"HTTP/1.1 413 ")
    assert request(replay, "GET", "/api/snapshot", headers=replay.headers())[0] == 200


def test_websockets_beyond_the_cap_are_refused_and_the_api_stays_responsive(
    replay: Gcs,
) -> None:
    with contextlib.ExitStack() as stack:
        clients = []
        for _ in range(MAX_CLIENTS):
            ws = stack.enter_context(websocket(replay))
            clients.append(ws)
            assert json.loads(ws.recv(timeout=DEADLINE))["type"] == "hello"
        for _ in range(5):
            assert refused_websocket(replay) == 503
        status, snap = request(replay, "GET", "/api/snapshot", headers=replay.headers())
        assert status == 200
        assert snap["source"] == "replay"
        clients.pop().close()  # one leaves: a new one gets its place
        stack.enter_context(poll("a free place", lambda: _try_websocket(replay)))


def _try_websocket(gcs: Gcs) -> ClientConnection | None:
    try:
        return websocket(gcs)
    except InvalidStatus as exc:
        if exc.response.status_code != 503:
            raise
        return None


# ---------------------------------------------------------------------------- item 8
def test_neither_the_key_nor_the_token_is_ever_served(live: Live) -> None:
    gcs = live.gcs
    secrets_ = (live.key, live.key.encode().hex(), gcs.token)
    served: list[str] = []
    for path in ("/", "/static/gcs.js", "/static/gcs.css"):
        served.append(str(request(gcs, "GET", path)[1]))
    served.append(json.dumps(request(gcs, "GET", "/api/snapshot", headers=gcs.headers())[1]))
    with websocket(gcs) as ws:
        served.extend(str(ws.recv(timeout=DEADLINE)) for _ in range(4))  # hello, snapshots
    for body in (b"{", b'{"command": "launch"}', b'{"command": "set_gains", "gains": {"kq": 1}}'):
        served.append(json.dumps(command(gcs, body)[1]))
    served.append(json.dumps(request(gcs, "GET", "/api/snapshot")[1]))  # the 401
    assert refused_websocket(gcs, token="wrong") == 401
    for text in served:
        for secret in secrets_:
            assert secret not in text


def test_the_logs_hold_no_traceback_no_key_and_the_token_only_in_the_url(
    live: Live, replay: Gcs
) -> None:
    for gcs, key in ((live.gcs, live.key), (replay, None)):
        out = gcs.stop()
        assert "Traceback" not in out
        assert "RecursionError" not in out
        if key is not None:
            assert key not in out
            assert key.encode().hex() not in out
        lines = [line for line in out.splitlines() if gcs.token in line]
        assert lines == [f"GCS page: http://127.0.0.1:{gcs.port}/#token={gcs.token}"]
