"""The GCS web application: the page, its WebSocket push and its command endpoint.

:func:`create_app` wraps one :class:`~platoonlab.gcs.source.SnapshotSource`:

- ``GET /`` the page (``static/index.html``, plain HTML/CSS/JS shipped in the package);
- ``WS /ws`` every connected browser receives ``{"type": "hello", ...}`` with the
  recent history (for the rolling plots), then ``{"type": "snapshot", "seq": n, ...}``
  ``rate`` times per second; all browsers get the same message for the same ``seq``;
- ``POST /api/command`` ``{"command": "estop", "target": -1, "gains": {...}, "value": x}``:
  parsed, validated by the source and carried out; ``200 {"ok": true, "message": ...}`` or
  ``400 {"ok": false, "error": "<one line>"}`` and nothing changed;
- ``GET /api/snapshot`` the newest snapshot as JSON.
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

from platoonlab.errors import PlatoonlabError
from platoonlab.gcs.source import SnapshotSource, parse

STATIC = Path(__file__).parent / "static"
SEND_TIMEOUT = 2.0  # a browser that does not take a message within this is dropped [s]


def history_entry(data: dict[str, Any]) -> dict[str, Any]:
    """The compact sample the rolling plots keep (from :meth:`Snapshot.to_json`): ``t`` and
    per-vehicle speed v [m/s], acceleration a [m/s^2] and spacing error e [m]."""
    return {
        "t": data["t"],
        "v": [v["v"] for v in data["vehicles"]],
        "a": [v["a"] for v in data["vehicles"]],
        "e": [v["spacing_error"] for v in data["vehicles"]],
    }


class Hub:
    """The connected browsers and the samples a newly connected one is sent first."""

    def __init__(self, source: SnapshotSource, rate: float, keep: float) -> None:
        self.source = source
        self.period = 1.0 / rate  # [s]
        self.clients: set[WebSocket] = set()
        self.history: deque[dict[str, Any]] = deque(maxlen=max(1, round(keep * rate)))
        self.pushed = 0

    async def run(self) -> None:
        """Push a snapshot to every browser each period, until cancelled."""
        while True:
            snap = await run_in_threadpool(self.source.snapshot)
            data = snap.to_json()
            entry = history_entry(data)
            if self.history and entry["t"] is not None and entry["t"] < self.history[-1]["t"]:
                self.history.clear()  # replay went backwards
            self.history.append(entry)
            envelope = {"type": "snapshot", "seq": self.pushed, "clients": len(self.clients)}
            text = json.dumps({**envelope, "snapshot": data})
            await self.broadcast(text)
            self.pushed += 1
            await asyncio.sleep(self.period)

    async def broadcast(self, text: str) -> None:
        clients = list(self.clients)
        results = await asyncio.gather(
            *(asyncio.wait_for(ws.send_text(text), SEND_TIMEOUT) for ws in clients),
            return_exceptions=True,
        )
        for ws, res in zip(clients, results, strict=True):
            if isinstance(res, BaseException):
                self.clients.discard(ws)

    def hello(self) -> str:
        return json.dumps(
            {
                "type": "hello",
                "commands": sorted(self.source.commands),
                "history": list(self.history),
                "rate": 1.0 / self.period,
            }
        )


def create_app(source: SnapshotSource, *, rate: float = 10.0, keep: float = 60.0) -> FastAPI:
    """The FastAPI app serving ``source`` (``rate`` [Hz] pushes, ``keep`` [s] of history)."""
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

    app = FastAPI(title="platoonlab GCS", lifespan=lifespan, docs_url=None, redoc_url=None)
    app.state.hub = hub
    app.mount("/static", StaticFiles(directory=STATIC), name="static")

    @app.get("/")
    async def index() -> FileResponse:
        return FileResponse(STATIC / "index.html")

    @app.get("/api/snapshot")
    async def snapshot() -> JSONResponse:
        snap = await run_in_threadpool(source.snapshot)
        return JSONResponse(snap.to_json())

    @app.post("/api/command")
    async def command(request: Request) -> JSONResponse:
        try:
            body = await request.json()
        except ValueError:
            return JSONResponse({"ok": False, "error": "command: body is not JSON"}, 400)
        try:
            cmd = parse(body)
            if cmd.name not in source.commands:
                return JSONResponse(
                    {"ok": False, "error": f"{cmd.name}: not available from this source"}, 400
                )
            message = await run_in_threadpool(source.command, cmd)
        except PlatoonlabError as exc:
            return JSONResponse({"ok": False, "error": str(exc)}, 400)
        return JSONResponse({"ok": True, "message": message})

    @app.websocket("/ws")
    async def ws(websocket: WebSocket) -> None:
        await websocket.accept()
        await websocket.send_text(hub.hello())
        hub.clients.add(websocket)
        try:
            while True:  # the page sends nothing; this notices it leaving
                await websocket.receive_text()
        except WebSocketDisconnect:
            pass
        finally:
            hub.clients.discard(websocket)

    return app
