"""Run the GCS app with uvicorn in a background thread (``with GcsServer(...) as s: s.url``).

Binds ``127.0.0.1`` unless told otherwise (``[runtime] gcs_host``); port 0 picks a free one.
Each server draws its own access token (:mod:`~platoonlab.gcs.access`); :attr:`GcsServer.url`
is the page's address with it (``http://127.0.0.1:8765/#token=...``), the one to open.
:meth:`GcsServer.wait` blocks the CLI until Ctrl-C / SIGTERM.
"""

from __future__ import annotations

import signal
import socket
import threading
import time

import uvicorn

from platoonlab.errors import PlatoonlabError
from platoonlab.gcs.access import Access
from platoonlab.gcs.app import MAX_CLIENTS, WS_MAX_MESSAGE, create_app
from platoonlab.gcs.source import SnapshotSource
from platoonlab.interrupt import SignalStop

STARTUP_TIMEOUT = 10.0  # [s]


class ServerError(PlatoonlabError, OSError):
    """The web server could not start (port taken, address not available)."""


def _bind(host: str, port: int) -> socket.socket:
    """A TCP socket bound to ``host:port`` (the server listens on it), so that the port,
    and with it the ``Host`` the page is checked against, is known before serving."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, port))
    except OSError as exc:
        sock.close()
        raise ServerError(f"gcs: cannot listen on {host}:{port}: {exc.strerror}") from None
    return sock


class GcsServer:
    """The page for ``source`` at ``http://host:port`` while the ``with`` block runs."""

    def __init__(
        self,
        source: SnapshotSource,
        host: str = "127.0.0.1",
        port: int = 0,
        rate: float = 10.0,
        *,
        token: str | None = None,
        max_clients: int = MAX_CLIENTS,
    ) -> None:
        """``token``: the access token (default: a fresh random one; pass a server's
        :attr:`token` to let its pages reconnect to a restarted server)."""
        self.source = source
        self.host = host
        self.port = port
        self.access = Access.for_bind(host, port, token)
        self.app = create_app(source, access=self.access, rate=rate, max_clients=max_clients)
        self._config = uvicorn.Config(
            self.app,
            host=host,
            port=port,
            log_level="warning",
            lifespan="on",
            ws="websockets-sansio",
            ws_max_size=WS_MAX_MESSAGE,
            access_log=False,
        )
        self._server = uvicorn.Server(self._config)
        self._thread: threading.Thread | None = None

    @property
    def token(self) -> str:
        """The access token of this server's page (a secret: print it only to the operator)."""
        return self.access.token

    @property
    def base_url(self) -> str:
        """``http://host:port``, without the token."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The page's address with its access token in the fragment (never sent over HTTP)."""
        return f"{self.base_url}/#token={self.token}"

    def start(self) -> GcsServer:
        sock = _bind(self.host, self.port)
        self.port = int(sock.getsockname()[1])
        self.access.port = self.port
        self._thread = threading.Thread(
            target=self._server.run, kwargs={"sockets": [sock]}, name="gcs-web", daemon=True
        )
        self._thread.start()
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise ServerError(f"gcs: the web server did not start on {self.host}:{self.port}")
            time.sleep(0.02)
        return self

    def stop(self) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=STARTUP_TIMEOUT)
            self._thread = None

    def wait(self, duration: float | None = None) -> None:
        """Block until Ctrl-C, SIGTERM or ``duration`` [s, wall clock] (main thread only)."""
        stop = SignalStop()  # its handler takes no lock: a second signal cannot deadlock
        end = None if duration is None else time.monotonic() + duration
        old = signal.signal(signal.SIGTERM, stop.handler)
        try:
            while not stop.wait(0.2):
                if self._thread is None or not self._thread.is_alive():
                    return
                if end is not None and time.monotonic() >= end:
                    return
        except KeyboardInterrupt:
            pass
        finally:
            signal.signal(signal.SIGTERM, old)

    def __enter__(self) -> GcsServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()
