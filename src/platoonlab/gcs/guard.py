"""ASGI middleware in front of the GCS app: Host, Origin, access token and body size.

Every request and WebSocket handshake is checked before the app sees it
(:mod:`~platoonlab.gcs.access` explains the token):

- ``Host`` not naming this server, or an ``Origin`` other than its own: **403**;
- no token or a wrong one: **401**, except for the page itself (``/``, ``/static/...``,
  which hold no data and no secret) — the data and the commands are all under ``/api/``
  and ``/ws``;
- a body above :data:`~platoonlab.gcs.body.MAX_BODY`: **413**, at once when
  ``Content-Length`` announces it, otherwise as soon as the received part exceeds it; the
  rest is never read. The app gets the buffered body.

A refused WebSocket gets the HTTP status as its handshake response (ASGI's
``websocket.http.response``), or a plain 403 from servers without that extension.
"""

from __future__ import annotations

import json

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from platoonlab.gcs.access import TOKEN_HEADER, Access
from platoonlab.gcs.body import MAX_BODY

PUBLIC_PATHS = ("/", "/favicon.ico")
PUBLIC_PREFIX = "/static/"
UNAUTHORIZED = (
    "credential: missing or wrong access token"
    " (open the page with the URL the GCS printed when it started, …/#token=…)"
)


class RefusedError(Exception):
    """A request refused with an HTTP ``status`` and one line of ``error``."""

    def __init__(self, status: int, error: str) -> None:
        super().__init__(error)
        self.status = status
        self.error = error


class Guard:
    """Wraps ``app``: checks every request against ``access`` (see the module docstring)."""

    def __init__(self, app: ASGIApp, access: Access, max_body: int = MAX_BODY) -> None:
        self.app = app
        self.access = access
        self.max_body = max_body

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        try:
            self.check(scope)
            if kind == "http":
                receive = await self._buffered(scope, receive)
        except RefusedError as refused:
            if kind == "websocket":
                await deny_websocket(scope, receive, send, refused)
            else:
                await respond(send, refused)
            return
        await self.app(scope, receive, send)

    def check(self, scope: Scope) -> None:
        """Raise :class:`RefusedError` unless Host, Origin and (off the page) the token are good."""
        headers = Headers(scope=scope)
        host = headers.get("host")
        if not self.access.host_ok(host):
            raise RefusedError(403, f"host: {_shown(host)} is not this GCS server")
        origin = headers.get("origin")
        if not self.access.origin_ok(origin):
            raise RefusedError(403, f"origin: {_shown(origin)} may not use this GCS server")
        path = str(scope.get("path", ""))
        if scope["type"] == "http" and (path in PUBLIC_PATHS or path.startswith(PUBLIC_PREFIX)):
            return
        token = headers.get(TOKEN_HEADER)
        if token is None and scope["type"] == "websocket":
            offered = [p.strip() for p in headers.get("sec-websocket-protocol", "").split(",")]
            token = self.access.token_of_protocols(offered)
        if not self.access.token_ok(token):
            raise RefusedError(401, UNAUTHORIZED)

    async def _buffered(self, scope: Scope, receive: Receive) -> Receive:
        """Read the whole body (at most ``max_body`` bytes) and replay it to the app."""
        length = Headers(scope=scope).get("content-length")
        if length is not None:
            if not length.strip().isdigit():
                raise RefusedError(400, f"content-length: not a number, got {_shown(length)}")
            if int(length) > self.max_body:
                raise RefusedError(413, f"body: larger than {self.max_body} bytes")
        chunks: list[bytes] = []
        size = 0
        while True:
            message = await receive()
            if message["type"] != "http.request":  # the client left
                return _replay([message], receive)
            chunk = bytes(message.get("body", b""))
            size += len(chunk)
            if size > self.max_body:
                raise RefusedError(413, f"body: larger than {self.max_body} bytes")
            chunks.append(chunk)
            if not message.get("more_body", False):
                break
        return _replay([{"type": "http.request", "body": b"".join(chunks)}], receive)


def _shown(value: str | None, limit: int = 80) -> str:
    """A header value for an error line: quoted, at most ``limit`` characters."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _replay(first: list[Message], receive: Receive) -> Receive:
    pending = list(first)

    async def replayed() -> Message:
        if pending:
            return pending.pop(0)
        return await receive()

    return replayed


def _json(refused: RefusedError) -> bytes:
    return json.dumps({"ok": False, "error": refused.error}).encode()


def _headers(refused: RefusedError, body: bytes) -> list[tuple[bytes, bytes]]:
    headers = [
        (b"content-type", b"application/json"),
        (b"content-length", str(len(body)).encode()),
    ]
    if refused.status == 401:
        headers.append((b"www-authenticate", b'GCS-Token realm="platoonlab GCS"'))
    if refused.status == 413:
        headers.append((b"connection", b"close"))
    return headers


async def respond(send: Send, refused: RefusedError) -> None:
    """Send ``refused`` as a JSON HTTP response ``{"ok": false, "error": ...}``."""
    body = _json(refused)
    await send(
        {
            "type": "http.response.start",
            "status": refused.status,
            "headers": _headers(refused, body),
        }
    )
    await send({"type": "http.response.body", "body": body})


async def deny_websocket(scope: Scope, receive: Receive, send: Send, refused: RefusedError) -> None:
    """Refuse a WebSocket handshake with ``refused``'s status (or 403 without the extension)."""
    message = await receive()
    if message["type"] != "websocket.connect":
        return
    if "websocket.http.response" not in scope.get("extensions", {}):
        await send({"type": "websocket.close", "code": 1008})
        return
    body = _json(refused)
    await send(
        {
            "type": "websocket.http.response.start",
            "status": refused.status,
            "headers": _headers(refused, body),
        }
    )
    await send({"type": "websocket.http.response.body", "body": body})
