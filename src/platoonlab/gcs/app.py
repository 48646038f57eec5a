"""The GCS web application: the page, its WebSocket push and its command endpoint.

:func:`create_app` wraps one :class:`~platoonlab.gcs.source.SnapshotSource`, behind the
:class:`~platoonlab.gcs.guard.Guard` (Host, Origin, access token, body size):

- ``GET /`` the page (``static/index.html``, plain HTML/CSS/JS shipped in the package);
- ``WS /ws`` (token required) every connected browser receives ``{"type": "hello", ...}``
  with the recent history (for the rolling plots), then ``{"type": "snapshot", "seq": n,
  ...}`` ``rate`` times per second; all browsers get the same message for the same ``seq``.
  At most ``max_clients`` at once: one more is refused with 503 before it is accepted;
- ``POST /api/command`` (token required, ``Content-Type: application/json``, else 415)
  ``{"command": "estop", "target": -1, "gains": {...}, "value": x}``: parsed, validated by
  the source and carried out; ``200 {"ok": true, "message": ...}``, or ``{"ok": false,
  "error": "<one line>"}`` and nothing changed: 400 for a malformed command (not JSON,
  nested deeper than :data:`~platoonlab.gcs.body.MAX_DEPTH`, unknown field), 422 for
  values the source refuses (a gain not finite, out of range or destabilising);
- ``GET /api/snapshot`` (token required) the newest snapshot as JSON.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
from collections import deque
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

from fastapi import FastAPI, Request, WebSocket, WebSocketDisconnect
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles

from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.gcs import body
from platoonlab.gcs.access import PROTOCOL, Access
from platoonlab.gcs.guard import Guard
from platoonlab.gcs.source import SnapshotSource, parse

STATIC = Path(__file__).parent / "static"
MAX_CLIENTS = 32
"""Most WebSocket clients served at once (each costs one send per push)."""
WS_MAX_MESSAGE = 4096
"""Largest WebSocket message the server takes from a browser (the page sends none) [bytes]."""


def history_entry(data: dict[str, Any]) -> dict[str, Any]:
    """The compact sample the rolling plots keep (from :meth:`Snapshot.to_dict`): ``t`` and
    per-vehicle speed v [m/s], acceleration a [m/s^2] and spacing error e [m]."""
    return {
        "t": data["t"],
        "v": [v["v"] for v in data["vehicles"]],
        "a": [v["a"] for v in data["vehicles"]],
        "e": [v["spacing_error"] for v in data["vehicles"]],
    }


class Client:
    """One browser: the newest message not yet sent to it, and the task that sends it.

    A slow or stalled browser never holds the others up, and costs at most one pending
    message: a newer push replaces the one it has not taken yet.
    """

    def __init__(self, websocket: WebSocket) -> None:
        self.websocket = websocket
        self._pending: str | None = None
        self._ready = asyncio.Event()

    def post(self, text: str) -> None:
        self._pending = text
        self._ready.set()

    async def pump(self) -> None:
        """Send what is posted, newest only, until cancelled or the browser is gone."""
        while True:
            await self._ready.wait()
            self._ready.clear()
            text, self._pending = self._pending, None
            if text is not None:
                await self.websocket.send_text(text)


class Hub:
    """The connected browsers and the samples a newly connected one is sent first."""

    def __init__(self, source: SnapshotSource, rate: float, keep: float) -> None:
        self.source = source
        self.period = 1.0 / rate  # [s]
        self.clients: set[Client] = set()
        self.admitted = 0  # clients past the cap check, accepted or being accepted
        self.history: deque[dict[str, Any]] = deque(maxlen=max(1, round(keep * rate)))
        self.pushed = 0

    async def run(self) -> None:
        """Push a snapshot to every browser each period, until cancelled."""
        while True:
            snap = await run_in_threadpool(self.source.snapshot)
            data = snap.to_dict()
            entry = history_entry(data)
            if self.history and entry["t"] is not None and entry["t"] < self.history[-1]["t"]:
                self.history.clear()  # replay went backwards
            self.history.append(entry)
            envelope = {"type": "snapshot", "seq": self.pushed, "clients": len(self.clients)}
            text = json.dumps({**envelope, "snapshot": data})
            for client in self.clients:
                client.post(text)
            self.pushed += 1
            await asyncio.sleep(self.period)

    def hello(self) -> str:
        return json.dumps(
            {
                "type": "hello",
                "commands": sorted(self.source.commands),
                "history": list(self.history),
                "rate": 1.0 / self.period,
            }
        )


def create_app(
    source: SnapshotSource,
    *,
    access: Access,
    rate: float = 10.0,
    keep: float = 60.0,
    max_clients: int = MAX_CLIENTS,
    max_body: int = body.MAX_BODY,
) -> FastAPI:
    """The FastAPI app serving ``source`` (``rate`` [Hz] pushes, ``keep`` [s] of history)
    to the clients ``access`` lets in."""
    hub = Hub(source, rate, keep)

    @contextlib.asynccontextmanager
    async def lifespan(_app: FastAPI) -> AsyncIterator[None]:
        task = asyncio.create_task(hub.run())
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task

    app = FastAPI(
        title="platoonlab GCS",
        lifespan=lifespan,
        docs_url=None,
        redoc_url=None,
        openapi_url=None,
    )
    app.state.hub = hub
    app.state.access = access
    app.add_middleware(Guard, access=access, max_body=max_body)
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/")
    async def index() -> FileResponse:
        return FileResponse(STATIC / "index.html", headers={"Cache-Control": "no-store"})

    @app.get("/api/snapshot")
    async def snapshot() -> JSONResponse:
        snap = await run_in_threadpool(source.snapshot)
        return JSONResponse(snap.to_dict())

    @app.post("/api/command")
    async def command(request: Request) -> JSONResponse:
        kind = request.headers.get("content-type", "").split(";")[0].strip().lower()
        if kind != "application/json":
            return _error(415, f"content-type: must be application/json, got {kind or 'none'!r}")
        try:
            cmd = parse(body.loads(await request.body()))
            if cmd.name not in source.commands:
                return _error(400, f"{cmd.name}: not available from this source")
            message = await run_in_threadpool(source.command, cmd)
        except ConfigError as exc:
            return _error(422, str(exc))
        except PlatoonlabError as exc:
            return _error(400, str(exc))
        return JSONResponse({"ok": True, "message": message})

    @app.websocket("/ws")
    async def ws(websocket: WebSocket) -> None:
        if hub.admitted >= max_clients:
            text = f"clients: this GCS serves at most {max_clients} pages at once"
            await _deny(websocket, JSONResponse({"ok": False, "error": text}, 503))
            return
        hub.admitted += 1
        client = Client(websocket)
        pump: asyncio.Task[None] | None = None
        try:
            offered = websocket.scope.get("subprotocols", [])
            await websocket.accept(subprotocol=PROTOCOL if PROTOCOL in offered else None)
            await websocket.send_text(hub.hello())
            hub.clients.add(client)
            pump = asyncio.create_task(client.pump())
            # the page sends nothing; this notices it leaving (and ignores anything else)
            while (await websocket.receive())["type"] != "websocket.disconnect":
                pass
        except WebSocketDisconnect:
            pass
        finally:
            hub.clients.discard(client)
            hub.admitted -= 1
            if pump is not None:
                pump.cancel()
                with contextlib.suppress(
                    asyncio.CancelledError, WebSocketDisconnect, OSError, RuntimeError
                ):
                    await pump

    return app


def _error(status: int, error: str) -> JSONResponse:
    return JSONResponse({"ok": False, "error": error}, status)


async def _deny(websocket: WebSocket, response: JSONResponse) -> None:
    """Refuse a handshake with ``response`` (a plain close, 403, without the extension)."""
    if "websocket.http.response" in websocket.scope.get("extensions", {}):
        await websocket.send_denial_response(response)
    else:
        await websocket.close(code=1013)  # try again later
