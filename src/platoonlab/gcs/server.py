"""Run the GCS app with uvicorn in a background thread (``with GcsServer(...) as s: s.url``).

Binds ``127.0.0.1`` unless told otherwise (``[runtime] gcs_host``); port 0 picks a free one.
:meth:`GcsServer.wait` blocks the CLI until Ctrl-C / SIGTERM.
"""

from __future__ import annotations

import signal
import threading
import time
from types import FrameType

import uvicorn

from platoonlab.errors import PlatoonlabError
from platoonlab.gcs.app import create_app
from platoonlab.gcs.source import SnapshotSource

STARTUP_TIMEOUT = 10.0  # [s]


class ServerError(PlatoonlabError, OSError):
    """The web server could not start (port taken, address not available)."""


class GcsServer:
    """The page for ``source`` at ``http://host:port`` while the ``with`` block runs."""

    def __init__(
        self, source: SnapshotSource, host: str = "127.0.0.1", port: int = 0, rate: float = 10.0
    ) -> None:
        self.source = source
        self.host = host
        self.app = create_app(source, rate=rate)
        config = uvicorn.Config(
            self.app,
            host=host,
            port=port,
            log_level="warning",
            lifespan="on",
            ws="websockets-sansio",
        )
        self._server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None
        self.port = port

    @property
    def url(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    def start(self) -> GcsServer:
        self._thread = threading.Thread(target=self._server.run, name="gcs-web", daemon=True)
        self._thread.start()
        deadline = time.monotonic() + STARTUP_TIMEOUT
        while not self._server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise ServerError(f"gcs: the web server did not start on {self.host}:{self.port}")
            time.sleep(0.02)
        sockets = [s for srv in self._server.servers for s in srv.sockets]
        self.port = int(sockets[0].getsockname()[1])
        return self

    def stop(self) -> None:
        self._server.should_exit = True
        if self._thread is not None:
            self._thread.join(timeout=STARTUP_TIMEOUT)
            self._thread = None

    def wait(self, duration: float | None = None) -> None:
        """Block until Ctrl-C, SIGTERM or ``duration`` [s, wall clock] (main thread only)."""
        stop = threading.Event()
        end = None if duration is None else time.monotonic() + duration

        def on_signal(_signum: int, _frame: FrameType | None) -> None:
            stop.set()

        old = signal.signal(signal.SIGTERM, on_signal)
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
