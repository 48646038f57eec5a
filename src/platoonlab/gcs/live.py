"""The live platoon as a :class:`~platoonlab.gcs.source.SnapshotSource`.

:class:`LiveSource` hands the page the snapshots of the GCS backend
(:class:`~platoonlab.gcs.backend.GcsBackend`: it subscribes to the vehicles, folds their
messages with the reducer replay uses too, notices lost vehicles by heartbeat and signs
every command with the platoon's HMAC key) and routes the page's commands to the
backend's validated calls (:data:`COMMANDS`). :func:`serve_backend` starts the page next
to a running platform::

    with Platform(config_path) as platform, serve_backend(platform.backend) as page:
        platform.start()
        print(page.url)
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Protocol

from platoonlab.config import Config
from platoonlab.gcs.server import GcsServer
from platoonlab.gcs.snapshot import Snapshot
from platoonlab.gcs.source import Command, refuse


class Backend(Protocol):
    """What :class:`LiveSource` uses of :class:`~platoonlab.gcs.backend.GcsBackend`."""

    config: Config

    def snapshot(self) -> Snapshot: ...

    def command(self, name: str, target: int = -1) -> Any: ...

    def set_gains(self, gains: dict[str, Any], target: int = -1) -> Any: ...


class LiveSource:
    """The page's view of a running platoon through its GCS backend."""

    def __init__(self, backend: Backend) -> None:
        self.backend = backend
        self.config = backend.config

    @property
    def commands(self) -> frozenset[str]:
        return frozenset(COMMANDS)

    def snapshot(self) -> Snapshot:
        return self.backend.snapshot()

    def command(self, command: Command) -> str:
        handler = COMMANDS.get(command.name)
        if handler is None:
            raise refuse("on a live platoon", command)
        handler(self.backend, command)
        who = "every vehicle" if command.target == -1 else f"vehicle {command.target}"
        if command.name == "set_gains":
            text = ", ".join(f"{k} = {v:g}" for k, v in command.gains.items())
            return f"gains {text} sent to {who}"
        return f"{command.name} sent to {who}"


def _simple(backend: Backend, command: Command) -> None:
    backend.command(command.name, command.target)


def _gains(backend: Backend, command: Command) -> None:
    backend.set_gains(dict(command.gains), command.target)  # ConfigError: nothing sent


COMMANDS: dict[str, Callable[[Backend, Command], None]] = {
    "start": _simple,
    "stop": _simple,
    "estop": _simple,
    "record_start": _simple,
    "record_stop": _simple,
    "set_gains": _gains,
}
"""Page command -> backend call."""


def serve_backend(
    backend: Backend, host: str | None = None, port: int | None = None, rate: float = 10.0
) -> GcsServer:
    """A (not yet started) page server for ``backend``; ``[runtime] gcs_host/gcs_port`` by
    default. Use it as a context manager."""
    rt = backend.config.runtime
    return GcsServer(
        LiveSource(backend),
        host=rt.gcs_host if host is None else host,
        port=rt.gcs_port if port is None else port,
        rate=rate,
    )
