"""The live platoon as a :class:`~platoonlab.gcs.source.SnapshotSource`.

:class:`LiveSource` adapts the runtime's :class:`~platoonlab.runtime.gcs.GcsBackend` (which
subscribes to the vehicles, notices lost ones by heartbeat and signs every command with the
platoon's HMAC key) to the page: modes in the page's names, vehicle lengths from the
config, the gains the backend last sent, and the page's commands routed to the backend's
validated calls (:data:`COMMANDS`). :func:`serve_backend` starts the page next to a running
platform::

    with Platform(config_path) as platform, serve_backend(platform.backend) as page:
        platform.start()
        print(page.url)
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, Protocol

from platoonlab.config import Config
from platoonlab.gcs.server import GcsServer
from platoonlab.gcs.snapshot import LOST, LinkView, Snapshot, Thresholds, VehicleView
from platoonlab.gcs.source import Command, refuse


class Backend(Protocol):
    """What :class:`LiveSource` uses of :class:`~platoonlab.runtime.gcs.GcsBackend`."""

    config: Config
    gains: list[Any]  # per-vehicle controller Params (pydantic models)

    def snapshot(self) -> Any: ...

    def command(self, name: str, target: int = -1) -> Any: ...

    def set_gains(self, gains: dict[str, Any], target: int = -1) -> Any: ...


def default_thresholds(config: Config) -> Thresholds:
    """Gap alarm below ``[runtime] gap_alarm`` [m], by default below the smallest standstill
    distance d: closer than the spacing policy allows even at rest (desired gap ``h v + d``)."""
    if config.runtime.gap_alarm is not None:
        return Thresholds(gap_min=config.runtime.gap_alarm)
    return Thresholds(gap_min=min(v.standstill for v in config.vehicles))


class LiveSource:
    """The page's view of a running platoon through its GCS backend."""

    def __init__(self, backend: Backend, thresholds: Thresholds | None = None) -> None:
        self.backend = backend
        self.config = backend.config
        self.thresholds = thresholds or default_thresholds(self.config)

    @property
    def commands(self) -> frozenset[str]:
        return frozenset(COMMANDS)

    def gains(self) -> dict[str, float]:
        """The gains the first follower runs with (what the form starts from)."""
        params = self.backend.gains[1 if len(self.backend.gains) > 1 else 0]
        return {
            k: float(v)
            for k, v in params.model_dump().items()
            if isinstance(v, int | float) and not isinstance(v, bool)
        }

    def snapshot(self) -> Snapshot:
        snap = self.backend.snapshot()
        lengths = [v.length for v in self.config.vehicles]
        vehicles = tuple(_vehicle(v, lengths[v.index]) for v in snap.vehicles)
        links = tuple(
            LinkView(
                receiver=ln.receiver,
                sender=ln.sender,
                delay=float(ln.delay),
                delay_mean=float(ln.delay_mean),
                loss=float(ln.loss),
                age=float(ln.age),
                stale=bool(ln.stale),
            )
            for ln in snap.links
        )
        times = [float(v.t) for v in snap.vehicles if math.isfinite(v.t)]
        t = max(times, default=0.0)
        return Snapshot(
            t=t,
            source="live",
            # The vehicles' own word (heartbeat), as replay reads it: platform time stays 0
            # from START to time zero (START_LEAD later), where "t > 0" said not started.
            started=any(v.started for v in snap.vehicles),
            recording=any(v.recording for v in snap.vehicles if v.alive),
            vehicles=vehicles,
            links=links,
            gains=self.gains(),
            thresholds=self.thresholds,
        )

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


def _vehicle(v: Any, length: float) -> VehicleView:
    return VehicleView(
        index=int(v.index),
        mode=LOST if v.mode == "lost" or not v.alive else str(v.mode).upper(),
        alive=bool(v.alive),
        p=float(v.p),
        v=float(v.v),
        a=float(v.a),
        u=float(v.u),
        gap=float(v.gap),
        spacing_error=float(v.spacing_error),
        length=float(length),
        heartbeat_age=float(v.heartbeat_age),
        dropped=int(v.dropped),
        alarm=str(v.alarm),
        missed=int(v.controller_missed) + int(v.lowlevel_missed),
    )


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
