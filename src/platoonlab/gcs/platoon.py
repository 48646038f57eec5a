"""The one GCS reducer: the platoon's messages in, the page's :class:`Snapshot` out.

:class:`PlatoonModel` takes decoded ``platoonlab_msgs`` objects (``VehicleState``,
``ControlCommand``, ``Heartbeat``, ``VehicleStatus``, ``LinkStats``) as they come: live in
arrival order from the bus (:class:`~platoonlab.gcs.backend.GcsBackend`), replayed in bag
order (:class:`~platoonlab.gcs.replay.ReplaySource`). Both call the same code, so a run and
the replay of its bag show the same numbers. It never does I/O and never reads a clock:
the caller passes each message's receive time and the snapshot's "now" [ns, wall clock].

Per vehicle it keeps the newest message of each kind by its send stamp (``stamp_ns``), so
a message that arrives late never replaces a newer one and the snapshot depends on which
messages arrived, not on their order. What each field of the
:class:`~platoonlab.gcs.snapshot.VehicleView` is read from:

- ``t, p, v, a, u, mode``: the newest beacon, one message, so the mode is the one the
  vehicle ran at ``t`` (before the first beacon: the newest heartbeat's mode);
- ``gap, spacing_error``: the newest ``ControlCommand``, one pair;
- ``started, recording``, ``alive`` and ``heartbeat_age``: the newest heartbeat and its
  receive time; a vehicle silent for ``heartbeat_timeout`` (or never heard) is LOST;
- ``alarm``, ``controller_missed``, ``lowlevel_missed``: the newest ``VehicleStatus``;
- ``dropped`` and the vehicle's incoming links: the newest ``LinkStats``.

Topics as in :mod:`platoonlab.runtime.keys`; one handler per topic (:data:`HANDLERS`).
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from platoonlab.config import Config
from platoonlab.gcs.snapshot import LOST, LinkView, Snapshot, Thresholds, VehicleView, mode_label

NAN = float("nan")


@dataclass
class _Heard:
    """The newest message of each kind from one vehicle."""

    state: Any = None  # VehicleState (beacon)
    cmd: Any = None  # ControlCommand
    heartbeat: Any = None  # Heartbeat
    heartbeat_ns: int | None = None  # receive time of the newest heartbeat [ns, wall clock]
    status: Any = None  # VehicleStatus
    links: Any = None  # LinkStats


@dataclass
class PlatoonModel:
    """The newest messages per vehicle and the snapshot they make; thread-safe."""

    lengths: Sequence[float]  # vehicle lengths [m], leader first
    heartbeat_timeout: float = 1.0  # silence after which a vehicle is LOST [s, wall clock]
    thresholds: Thresholds = field(default_factory=Thresholds)
    _heard: list[_Heard] = field(init=False)
    _lock: threading.Lock = field(init=False, default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self._heard = [_Heard() for _ in self.lengths]

    @classmethod
    def of(cls, config: Config) -> PlatoonModel:
        """The model of ``config``'s platoon: its lengths, heartbeat timeout and gap alarm
        (the live backend's; replay's when given the run's config)."""
        return cls(
            lengths=[v.length for v in config.vehicles],
            heartbeat_timeout=config.runtime.heartbeat_timeout,
            thresholds=default_thresholds(config),
        )

    @property
    def n(self) -> int:
        return len(self._heard)

    def reset(self) -> None:
        """Forget everything received (replay seeks backwards)."""
        with self._lock:
            self._heard = [_Heard() for _ in self.lengths]

    def feed(self, topic: str, vehicle: int | None, msg: Any, rx_ns: int) -> bool:
        """Take one message of ``topic`` from ``vehicle`` received at ``rx_ns`` [ns];
        False (and nothing changed) if it is not for the GCS."""
        handler = HANDLERS.get(topic)
        if handler is None or vehicle is None or not 0 <= vehicle < self.n:
            return False
        with self._lock:
            handler(self._heard[vehicle], msg, rx_ns)
        return True

    def snapshot(
        self,
        now_ns: int,
        *,
        source: str = "live",
        gains: Mapping[str, float] | None = None,
        replay: Mapping[str, Any] | None = None,
    ) -> Snapshot:
        """The platoon as known at wall-clock time ``now_ns`` [ns]."""
        with self._lock:
            vehicles = tuple(self._vehicle(i, heard, now_ns) for i, heard in enumerate(self._heard))
            reports = [(i, heard.links) for i, heard in enumerate(self._heard) if heard.links]
        links = sorted(
            (_link(i, ln) for i, stats in reports for ln in stats.links),
            key=lambda ln: (ln.receiver, ln.sender),
        )
        times = [v.t for v in vehicles if math.isfinite(v.t)]
        return Snapshot(
            stamp_ns=now_ns,
            t=max(times, default=0.0),
            source=source,
            started=any(v.started for v in vehicles),
            recording=any(v.recording for v in vehicles if v.alive),
            vehicles=vehicles,
            links=tuple(links),
            gains=dict(gains or {}),
            thresholds=self.thresholds,
            replay=dict(replay) if replay is not None else None,
        )

    def _vehicle(self, i: int, heard: _Heard, now_ns: int) -> VehicleView:
        beacon, cmd, beat, status = heard.state, heard.cmd, heard.heartbeat, heard.status
        age = (now_ns - heard.heartbeat_ns) * 1e-9 if heard.heartbeat_ns is not None else math.inf
        alive = age <= self.heartbeat_timeout
        said = beacon if beacon is not None else beat
        return VehicleView(
            index=i,
            mode=mode_label(int(said.mode)) if alive and said is not None else LOST,
            alive=alive,
            t=_field(beacon, "t"),
            p=_field(beacon, "p"),
            v=_field(beacon, "v"),
            a=_field(beacon, "a"),
            u=_field(beacon, "u"),
            gap=_field(cmd, "gap"),
            spacing_error=_field(cmd, "spacing_error"),
            length=float(self.lengths[i]),
            heartbeat_age=age,
            started=beat is not None and bool(beat.started),
            recording=beat is not None and bool(beat.recording),
            dropped=_dropped(heard.links),
            alarm=str(status.alarm_text) if status is not None and int(status.alarm) else "",
            controller_missed=int(status.controller_missed) if status is not None else 0,
            lowlevel_missed=int(status.lowlevel_missed) if status is not None else 0,
            lane=int(getattr(beacon, "lane", 0)) if beacon is not None else 0,
            phase=str(getattr(status, "phase", "")) if status is not None else "",
        )


def default_thresholds(config: Config) -> Thresholds:
    """Gap alarm below ``[runtime] gap_alarm`` [m], by default below the smallest standstill
    distance d: closer than the spacing policy allows even at rest (desired gap ``h v + d``)."""
    if config.runtime.gap_alarm is not None:
        return Thresholds(gap_min=config.runtime.gap_alarm)
    return Thresholds(gap_min=min(v.standstill for v in config.vehicles))


def _field(msg: Any, name: str) -> float:
    return float(getattr(msg, name)) if msg is not None else NAN


def _dropped(links: Any) -> int:
    """Messages the vehicle dropped: forged, replayed, malformed (from its LinkStats)."""
    if links is None:
        return 0
    return int(links.forged + links.replayed + links.malformed)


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

    def handle(heard: _Heard, msg: Any, _rx_ns: int) -> None:
        if _newer(getattr(heard, slot), msg):
            setattr(heard, slot, msg)

    return handle


def _heartbeat(heard: _Heard, msg: Any, rx_ns: int) -> None:
    if _newer(heard.heartbeat, msg):
        heard.heartbeat = msg
        heard.heartbeat_ns = max(rx_ns, heard.heartbeat_ns or 0)


Handler = Callable[[_Heard, Any, int], None]
HANDLERS: dict[str, Handler] = {
    "state": _keep("state"),
    "cmd": _keep("cmd"),
    "heartbeat": _heartbeat,
    "status": _keep("status"),
    "links": _keep("links"),
}
"""Topic (last part of the key expression) -> handler: the topics the GCS reads."""
