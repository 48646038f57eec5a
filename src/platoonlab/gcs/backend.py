"""The live GCS on the bus: the platoon's snapshot and the commands to it, as a Python API.

:class:`GcsBackend` subscribes to every vehicle's state, command, status, link statistics
and heartbeat and feeds them, in arrival order, to the GCS's one reducer
(:class:`~platoonlab.gcs.platoon.PlatoonModel`, which replay feeds from a bag), and sends
signed GCS commands. A vehicle whose heartbeats stop for ``[runtime] heartbeat_timeout``
shows as ``lost``. The page wraps it (:class:`~platoonlab.gcs.live.LiveSource`)::

    backend = GcsBackend(config, bus)
    backend.snapshot()                    # gcs.snapshot.Snapshot (to_dict() is JSON-ready)
    backend.command("estop")              # or start, stop, record_start, record_stop
    backend.set_gains({"kp": 0.2}, target=2)   # checked first: ConfigError, nothing sent
    backend.command("record_start")       # also this process's own recorder, if given
    remove = backend.on_update(callback)  # callback(snapshot) from the bus thread
    queue = backend.queue(loop)           # an asyncio.Queue fed with snapshots

Updates are throttled to ``update_rate`` [Hz, wall clock]. Run-time gains are checked
before anything is signed (:func:`~platoonlab.gcs.gains.check_gains`).
"""

from __future__ import annotations

import asyncio
import json
import threading
import time
from collections.abc import Callable
from typing import Any

from platoonlab.config import Config
from platoonlab.errors import ConfigError
from platoonlab.gcs.gains import check_gains
from platoonlab.gcs.platoon import HANDLERS, PlatoonModel
from platoonlab.gcs.snapshot import Snapshot
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import wall_ns
from platoonlab.runtime.recorder import Recorder

COMMANDS = {
    name.lower(): msgs.constant("GcsCommand", name)
    for name in ("START", "STOP", "ESTOP", "RECORD_START", "RECORD_STOP", "SET_GAINS")
}
START_LEAD = 0.5
"""START puts platform time zero this far in the future [s, wall clock]."""


class GcsBackend:
    """The GCS core over a :class:`~platoonlab.runtime.bus.Bus` (see the module docstring)."""

    def __init__(
        self,
        config: Config,
        bus: Bus,
        update_rate: float = 10.0,
        recorder: Recorder | None = None,
    ) -> None:
        self.config = config
        self.bus = bus
        self.recorder = recorder
        self.pid = config.runtime.platoon_id
        self.model = PlatoonModel.of(config)
        # Feeds and snapshots in turn: a snapshot stamped now holds every message fed so
        # far, all received (rx_ns) before now, as replay's cut-off at that stamp does.
        self._lock = threading.Lock()
        self._push_lock = threading.Lock()
        self._listeners: list[Callable[[Snapshot], None]] = []
        self._period_ns = round(1e9 / update_rate)
        self._last_push = 0
        self.gains = [v.gains for v in config.vehicles]
        for topic in HANDLERS:
            bus.subscribe(keys.vehicles(self.pid, topic), self._rx)

    # ------------------------------------------------------------------ in
    def _rx(self, rec: Received) -> None:
        with self._lock:
            if not self.model.feed(rec.topic, rec.vehicle, rec.msg, rec.rx_ns):
                return
        if not self._listeners:
            return
        # One pusher at a time, so that listeners see snapshots in order.
        with self._push_lock:
            now = wall_ns()
            if now - self._last_push < self._period_ns:
                return
            self._last_push = now
            snap = self.snapshot()
            for cb in list(self._listeners):
                cb(snap)

    # ------------------------------------------------------------------ out
    def snapshot(self) -> Snapshot:
        """The newest platoon state now; vehicles silent for ``heartbeat_timeout`` are lost."""
        gains = self.shown_gains()
        with self._lock:
            return self.model.snapshot(wall_ns(), source="live", gains=gains)

    def shown_gains(self) -> dict[str, float]:
        """The gains the first follower runs with (what the page's form starts from)."""
        params = self.gains[1 if len(self.gains) > 1 else 0]
        return {
            k: float(v)
            for k, v in params.model_dump().items()
            if isinstance(v, int | float) and not isinstance(v, bool)
        }

    def alive(self) -> list[bool]:
        """Which vehicles sent a heartbeat within ``heartbeat_timeout``."""
        return [v.alive for v in self.snapshot().vehicles]

    def wait_alive(self, timeout: float) -> bool:
        """Wait until every vehicle is alive (wall-clock ``timeout`` [s])."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(self.alive()):
                return True
            time.sleep(0.05)
        return False

    def on_update(self, callback: Callable[[Snapshot], None]) -> Callable[[], None]:
        """Call ``callback(snapshot)`` on updates (from the bus thread); returns a remover."""
        self._listeners.append(callback)
        return lambda: self._listeners.remove(callback)

    def queue(self, loop: asyncio.AbstractEventLoop, maxsize: int = 16) -> asyncio.Queue[Any]:
        """An asyncio queue of snapshots for ``loop`` (the oldest is dropped when full)."""
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=maxsize)

        def put(snap: Snapshot) -> None:
            if q.full():
                q.get_nowait()
            q.put_nowait(snap)

        def push(snap: Snapshot) -> None:
            loop.call_soon_threadsafe(put, snap)

        self.on_update(push)
        return q

    def command(self, name: str, target: int = -1, *, t0_ns: int | None = None) -> Any:
        """Send ``start``, ``stop``, ``estop``, ``record_start`` or ``record_stop``."""
        if name not in COMMANDS or name == "set_gains":
            known = ", ".join(k for k in COMMANDS if k != "set_gains")
            raise ConfigError(f"command: unknown GCS command {name!r} (known: {known})")
        self._check_target(target)
        if name == "start" and t0_ns is None:
            t0_ns = wall_ns() + round(START_LEAD * 1e9)
        if self.recorder is not None and target == -1:
            if name == "record_start":
                self.recorder.start()
            elif name == "record_stop":
                msg = self._send(COMMANDS[name], target, 0, "")
                self.recorder.stop()
                return msg
        return self._send(COMMANDS[name], target, t0_ns or 0, "")

    def set_gains(self, gains: dict[str, Any], target: int = -1) -> Any:
        """Check ``gains`` (:func:`~platoonlab.gcs.gains.check_gains`) and send them to
        ``target`` (-1: every vehicle).

        Raises :class:`ConfigError` with the reason, and sends nothing, when a value is
        not finite, out of its range, or leaves the platoon internally unstable.
        """
        self._check_target(target)
        checked = check_gains(self.config, self.gains, gains, target)
        sent = {k: getattr(next(iter(checked.values())), k) for k in gains}
        msg = self._send(COMMANDS["set_gains"], target, 0, json.dumps(sent))
        for i, g in checked.items():
            self.gains[i] = g
        return msg

    def _check_target(self, target: int) -> None:
        if target != -1 and not 0 <= target < self.config.n:
            raise ConfigError(f"target: must be -1 or 0..{self.config.n - 1}, got {target}")

    def _send(self, command: int, target: int, t0_ns: int, gains_json: str) -> Any:
        return self.bus.send(
            keys.gcs_command(self.pid),
            "GcsCommand",
            command=command,
            target=target,
            t0_ns=t0_ns,
            gains_json=gains_json,
        )
