"""Fold the platoon's messages into a :class:`~platoonlab.gcs.snapshot.Snapshot`.

:class:`PlatoonView` takes decoded ``platoonlab_msgs`` objects as they arrive (live from
the bus, or from a bag during replay) and keeps the newest of each per vehicle; it never
does I/O and never reads a clock: the caller passes the receive time and "now" [ns, wall
clock] so that replay and live use the same code. One handler per topic (registry
:data:`HANDLERS`), topics as in :mod:`platoonlab.runtime.keys`.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from platoonlab.gcs.snapshot import LOST, LinkView, Snapshot, Thresholds, VehicleView, mode_name

NAN = float("nan")


@dataclass
class _Vehicle:
    state: Any = None  # VehicleState (beacon)
    cmd: Any = None  # ControlCommand
    heartbeat: Any = None  # Heartbeat
    heartbeat_ns: int | None = None  # receive time of the newest heartbeat [ns]
    links: Any = None  # LinkStats


@dataclass
class PlatoonView:
    """The newest message of each kind per vehicle; thread-safe."""

    lengths: Sequence[float]  # vehicle lengths [m], leader first
    heartbeat_timeout: float = 1.0  # silence after which a vehicle is LOST [s, wall clock]
    gains: dict[str, float] = field(default_factory=dict)
    thresholds: Thresholds = field(default_factory=Thresholds)
    _vehicles: list[_Vehicle] = field(init=False)
    _lock: threading.Lock = field(init=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._vehicles = [_Vehicle() for _ in self.lengths]

    @property
    def n(self) -> int:
        return len(self._vehicles)

    def reset(self) -> None:
        """Forget everything received (replay seeks backwards)."""
        with self._lock:
            self._vehicles = [_Vehicle() for _ in self.lengths]

    def feed(self, topic: str, vehicle: int | None, msg: Any, rx_ns: int) -> bool:
        """Take one message of ``topic`` from ``vehicle``; False if it is not for the view."""
        handler = HANDLERS.get(topic)
        if handler is None or vehicle is None or not 0 <= vehicle < self.n:
            return False
        with self._lock:
            handler(self._vehicles[vehicle], msg, rx_ns)
        return True

    def snapshot(
        self, now_ns: int, *, source: str = "live", replay: Mapping[str, Any] | None = None
    ) -> Snapshot:
        """The platoon as known at wall-clock time ``now_ns``."""
        with self._lock:
            vehicles = tuple(self._view(i, rec, now_ns) for i, rec in enumerate(self._vehicles))
            links = tuple(
                _link(i, ln)
                for i, rec in enumerate(self._vehicles)
                if rec.links
                for ln in rec.links.links
            )
            times = [
                float(m.t)
                for rec in self._vehicles
                for m in (rec.state, rec.cmd, rec.heartbeat)
                if m is not None
            ]
            beats = [r.heartbeat for r in self._vehicles if r.heartbeat is not None]
            return Snapshot(
                t=max(times, default=0.0),
                source=source,
                started=any(bool(b.started) for b in beats),
                recording=any(bool(b.recording) for b in beats),
                vehicles=vehicles,
                links=links,
                gains=dict(self.gains),
                thresholds=self.thresholds,
                replay=dict(replay) if replay is not None else None,
            )

    def _view(self, i: int, rec: _Vehicle, now_ns: int) -> VehicleView:
        kin = rec.state  # the beacon, as the live backend shows it (not the sim's truth)
        # started (snapshot): any vehicle's newest heartbeat flag, as the live page reads it
        hb_age = (now_ns - rec.heartbeat_ns) * 1e-9 if rec.heartbeat_ns is not None else math.inf
        alive = hb_age <= self.heartbeat_timeout
        newest = max(
            (m for m in (rec.heartbeat, rec.cmd, rec.state) if m is not None),
            key=lambda m: int(m.stamp_ns),
            default=None,
        )
        # never heard of, or silent: LOST, as the live backend reports it
        mode = mode_name(int(newest.mode)) if alive and newest is not None else LOST
        return VehicleView(
            index=i,
            mode=mode,
            alive=alive,
            p=float(kin.p) if kin is not None else NAN,
            v=float(kin.v) if kin is not None else NAN,
            a=float(kin.a) if kin is not None else NAN,
            # the applied command, of the same beacon as p, v, a, as the live backend shows
            # it (runtime.gcs.VehicleView.u); ControlCommand.u_applied lags a control tick
            u=float(kin.u) if kin is not None else NAN,
            gap=_gap(rec),
            spacing_error=float(rec.cmd.spacing_error) if rec.cmd is not None else NAN,
            length=float(self.lengths[i]),
            heartbeat_age=hb_age,
            dropped=_dropped(rec),
        )


def _gap(rec: _Vehicle) -> float:
    """The newest measured gap [m] (ControlCommand or beacon, whichever is newer)."""
    msgs = [m for m in (rec.cmd, rec.state) if m is not None]
    if not msgs:
        return NAN
    return float(max(msgs, key=lambda m: int(m.stamp_ns)).gap)


def _dropped(rec: _Vehicle) -> int:
    """Messages the vehicle dropped: forged, replayed, malformed (from its LinkStats)."""
    if rec.links is None:
        return 0
    return int(rec.links.forged + rec.links.replayed + rec.links.malformed)


def _link(receiver: int, ln: Any) -> LinkView:
    return LinkView(
        receiver=receiver,
        sender=int(ln.sender),
        delay=float(ln.delay_last),
        delay_mean=float(ln.delay_mean),
        loss=float(ln.loss),
        age=float(ln.age),
        stale=bool(ln.stale),
    )


def _newer(old: Any, new: Any) -> bool:
    return old is None or int(new.stamp_ns) >= int(old.stamp_ns)


def _keep(slot: str) -> Handler:
    """A handler that keeps the newest message (by send stamp) in ``slot``."""

    def handle(rec: _Vehicle, msg: Any, _rx_ns: int) -> None:
        if _newer(getattr(rec, slot), msg):
            setattr(rec, slot, msg)

    return handle


def _heartbeat(rec: _Vehicle, msg: Any, rx_ns: int) -> None:
    if _newer(rec.heartbeat, msg):
        rec.heartbeat = msg
        rec.heartbeat_ns = max(rx_ns, rec.heartbeat_ns or 0)


Handler = Callable[[_Vehicle, Any, int], None]
HANDLERS: dict[str, Handler] = {
    "state": _keep("state"),
    "cmd": _keep("cmd"),
    "links": _keep("links"),
    "heartbeat": _heartbeat,
}
"""Topic (last part of the key expression) -> handler."""
