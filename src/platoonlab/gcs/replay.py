"""Replay a recorded platform run in the GCS page, with pause, speed and seek.

:func:`load` reads a recording (``platoonlab launch --bag DIR``: ``DIR/vehicle0/``, ...,
``DIR/gcs/``, or one recording folder) into time-ordered messages; a message recorded by
several processes (sent by one, received by others) is kept once, by its topic and
sequence number, and the GCS's own copy wins: it carries the GCS's receive stamp, the
time and order in which the live page took it. :class:`ReplaySource` plays them into the
reducer the live backend uses (:class:`~platoonlab.gcs.platoon.PlatoonModel`) by a clock
that runs ``speed`` times faster than the wall clock, so the page shows the run as it was
seen live (``tests/gcs/test_live_replay.py`` holds the two to the same numbers).
"""

from __future__ import annotations

import bisect
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from platoonlab.errors import InputError
from platoonlab.gcs.platoon import HANDLERS, PlatoonModel
from platoonlab.gcs.snapshot import Snapshot, Thresholds
from platoonlab.gcs.source import Command, refuse
from platoonlab.io import bags
from platoonlab.runtime import keys

SPEED_MIN = 0.05  # slowest replay [-]
SPEED_MAX = 50.0  # fastest replay [-]
GCS_RECORDING = "gcs"
"""The GCS's recording in a platform run folder (``platoonlab launch --bag DIR``)."""


@dataclass(frozen=True)
class Played:
    """One replayable message: bag stamp [ns], vehicle, topic and the decoded object."""

    stamp_ns: int
    vehicle: int
    topic: str
    msg: Any


@dataclass(frozen=True)
class Recording:
    """The messages of one run, oldest first, and what was learned about the platoon."""

    path: Path
    messages: tuple[Played, ...]
    vehicles: int  # highest vehicle index seen + 1

    @property
    def start_ns(self) -> int:
        return self.messages[0].stamp_ns

    @property
    def duration(self) -> float:
        """From the first to the last message [s, wall clock of the run]."""
        return (self.messages[-1].stamp_ns - self.messages[0].stamp_ns) * 1e-9


def load(root: str | Path) -> Recording:
    """Every GCS-relevant message of the recording(s) under ``root``, deduplicated (the
    GCS's copy first), ordered by bag stamp."""
    path = Path(root)
    seen: set[tuple[str, int]] = set()
    out: list[Played] = []
    found = bags.recordings(path)
    for name in sorted(found, key=lambda name: (name != GCS_RECORDING, name)):
        rec = found[name]
        for m in bags.read(rec):
            vehicle, topic = keys.parse(m.topic.lstrip("/"))
            if vehicle is None or topic not in HANDLERS:
                continue
            msg = m.decode()
            ident = (m.topic, int(msg.seq))
            if ident in seen:
                continue
            seen.add(ident)
            out.append(Played(m.timestamp, vehicle, topic, msg))
    if not out:
        topics = ", ".join(HANDLERS)
        raise InputError(f"{path}: no vehicle messages to replay ({topics})")
    out.sort(key=lambda p: p.stamp_ns)  # stable: equal stamps keep the GCS's order
    return Recording(path, tuple(out), max(p.vehicle for p in out) + 1)


class ReplaySource:
    """A :class:`~platoonlab.gcs.source.SnapshotSource` that plays a :class:`Recording`."""

    commands = frozenset({"pause", "resume", "speed", "seek"})

    def __init__(
        self,
        recording: Recording,
        *,
        lengths: Sequence[float] | None = None,
        heartbeat_timeout: float = 1.0,
        thresholds: Thresholds | None = None,
        speed: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        n = recording.vehicles if lengths is None else len(lengths)
        if n < recording.vehicles:
            raise InputError(
                f"{recording.path}: holds vehicle {recording.vehicles - 1},"
                f" the config has {n} vehicles"
            )
        self.recording = recording
        self.model = PlatoonModel(
            lengths=list(lengths) if lengths is not None else [0.0] * n,
            heartbeat_timeout=heartbeat_timeout,
            thresholds=thresholds or Thresholds(),
        )
        self._stamps = [p.stamp_ns for p in recording.messages]
        self._clock = clock
        self._lock = threading.Lock()
        self._speed = _check_speed(speed, "speed")
        self._paused = False
        self._position = 0.0  # [s] since the first message
        self._last = clock()
        self._fed = 0  # messages already in the model

    # --- playback ---------------------------------------------------------------------
    def _advance(self) -> None:
        now = self._clock()
        if not self._paused:
            self._position = min(
                self.recording.duration, self._position + (now - self._last) * self._speed
            )
        self._last = now
        upto = bisect.bisect_right(self._stamps, self._now_ns())
        for p in self.recording.messages[self._fed : upto]:
            self.model.feed(p.topic, p.vehicle, p.msg, p.stamp_ns)
        self._fed = max(self._fed, upto)

    def _now_ns(self) -> int:
        return self.recording.start_ns + round(self._position * 1e9)

    def state(self) -> dict[str, Any]:
        """Position and duration [s], speed [-], paused, ended."""
        return {
            "position": self._position,
            "duration": self.recording.duration,
            "speed": self._speed,
            "paused": self._paused,
            "ended": self._position >= self.recording.duration,
            "path": str(self.recording.path),
        }

    def snapshot(self) -> Snapshot:
        with self._lock:
            self._advance()
            return self.model.snapshot(self._now_ns(), source="replay", replay=self.state())

    # --- commands ---------------------------------------------------------------------
    def command(self, command: Command) -> str:
        handler = _COMMANDS.get(command.name)
        if handler is None:
            raise refuse("when replaying a bag", command)
        with self._lock:
            self._advance()
            return handler(self, command)

    def _pause(self, _command: Command) -> str:
        self._paused = True
        return f"paused at {self._position:.1f} s"

    def _resume(self, _command: Command) -> str:
        if self._position >= self.recording.duration:
            self._seek_to(0.0)
        self._paused = False
        return f"playing at {self._speed:g}x"

    def _set_speed(self, command: Command) -> str:
        self._speed = _check_speed(command.value)
        return f"speed {self._speed:g}x"

    def _seek(self, command: Command) -> str:
        if not 0.0 <= command.value <= self.recording.duration:
            raise InputError(
                f"value: seek position must be in [0, {self.recording.duration:.1f}] s,"
                f" got {command.value!r}"
            )
        self._seek_to(command.value)
        return f"at {self._position:.1f} s"

    def _seek_to(self, position: float) -> None:
        if position < self._position:
            self.model.reset()
            self._fed = 0
        self._position = position
        self._last = self._clock()
        self._advance()


def _check_speed(speed: float, where: str = "value") -> float:
    if not SPEED_MIN <= speed <= SPEED_MAX:
        raise InputError(
            f"{where}: replay speed must be in [{SPEED_MIN}, {SPEED_MAX}], got {speed!r}"
        )
    return float(speed)


_COMMANDS: dict[str, Callable[[ReplaySource, Command], str]] = {
    "pause": ReplaySource._pause,
    "resume": ReplaySource._resume,
    "speed": ReplaySource._set_speed,
    "seek": ReplaySource._seek,
}
