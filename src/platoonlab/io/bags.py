"""rosbag2 (MCAP) recordings that survive SIGKILL: a recording is a folder of short segments.

A recording folder holds complete rosbag2 bags ``seg_00000/``, ``seg_00001/``, ... (each
with its ``metadata.yaml`` and one ``.mcap`` file, readable on its own by ``ros2 bag``,
Foxglove and :class:`rosbags.rosbag2.Reader`). The segment being written lives in
``.open/seg_NNNNN/`` and is renamed into place only after it was closed, so the folder
never shows a half-written bag: a process killed with SIGKILL loses at most the open
segment (``[runtime] bag_segment`` seconds), never what was written before.

A platform run (``platoonlab launch --bag DIR``) writes one recording per process:
``DIR/vehicle0/``, ``DIR/vehicle1/``, ..., ``DIR/gcs/``.
"""

from __future__ import annotations

import shutil
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import Reader, StoragePlugin, Writer
from rosbags.rosbag2.errors import ReaderError

from platoonlab.errors import InputError
from platoonlab.io import msgs

OPEN_DIR = ".open"
SEGMENT_PREFIX = "seg_"


@dataclass(frozen=True)
class BagMessage:
    """One recorded message: topic, full type name, bag timestamp [ns] and CDR bytes."""

    topic: str
    msgtype: str
    timestamp: int
    data: bytes

    def decode(self) -> Any:
        """The message object (``platoonlab_msgs`` or a standard ROS 2 type)."""
        return msgs.decode(self.data, self.msgtype)


class SegmentedWriter:
    """Writes a recording as rosbag2 MCAP segments of ``segment`` seconds (wall clock)."""

    def __init__(self, root: str | Path, segment: float = 2.0) -> None:
        if segment <= 0:
            raise ValueError("segment must be > 0 s")
        self.root = Path(root)
        self.segment = segment
        self.root.mkdir(parents=True, exist_ok=True)
        done = segments(self.root)
        self._index = int(done[-1].name.removeprefix(SEGMENT_PREFIX)) + 1 if done else 0
        self._writer: Writer | None = None
        self._connections: dict[tuple[str, str], Any] = {}
        self._opened = 0.0
        self.count = 0

    def _open(self) -> None:
        staging = self.root / OPEN_DIR
        staging.mkdir(exist_ok=True)
        path = staging / f"{SEGMENT_PREFIX}{self._index:05d}"
        if path.exists():  # left by a killed process: never readable, drop it
            shutil.rmtree(path)
        writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
        writer.open()
        self._writer = writer
        self._connections = {}
        self._opened = time.monotonic()

    def write(self, topic: str, msgtype: str, data: bytes, timestamp: int) -> None:
        """Append one CDR message with bag timestamp ``timestamp`` [ns]."""
        if self._writer is not None and time.monotonic() - self._opened >= self.segment:
            self.rotate()
        if self._writer is None:
            self._open()
        assert self._writer is not None
        full = msgs.msgtype(msgtype)
        conn = self._connections.get((topic, full))
        if conn is None:
            conn = self._writer.add_connection(topic, full, typestore=msgs.typestore())
            self._connections[(topic, full)] = conn
        self._writer.write(conn, timestamp, data)
        self.count += 1

    def rotate(self) -> None:
        """Close the open segment and move it into place (a no-op when none is open)."""
        writer, self._writer = self._writer, None
        if writer is None:
            return
        # Taken out first: a close that fails (the folder is gone) is not tried again.
        writer.close()
        writer.path.rename(self.root / writer.path.name)
        self._index += 1

    def close(self) -> None:
        """Close the open segment; the recording is complete."""
        self.rotate()
        staging = self.root / OPEN_DIR
        if staging.is_dir() and not any(staging.iterdir()):
            staging.rmdir()

    def __enter__(self) -> SegmentedWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def segments(root: str | Path) -> list[Path]:
    """The complete segments of a recording, in order."""
    base = Path(root)
    if not base.is_dir():
        return []
    return sorted(p for p in base.iterdir() if p.is_dir() and p.name.startswith(SEGMENT_PREFIX))


def recordings(root: str | Path) -> dict[str, Path]:
    """The recordings of a platform run folder: ``{"vehicle0": path, ..., "gcs": path}``."""
    base = Path(root)
    if not base.is_dir():
        raise InputError(f"{base}: no such bag folder")
    if segments(base):
        return {base.name: base}
    return {p.name: p for p in sorted(base.iterdir()) if p.is_dir() and segments(p)}


def read(root: str | Path, topics: set[str] | None = None) -> Iterator[BagMessage]:
    """Every message of a recording (all its segments, in order), optionally of ``topics``."""
    found = segments(root)
    if not found:
        raise InputError(f"{root}: no complete bag segment (seg_*/metadata.yaml)")
    for seg in found:
        try:
            with Reader(seg) as reader:
                conns = [c for c in reader.connections if topics is None or c.topic in topics]
                if not conns:  # messages(connections=[]) would mean every connection
                    continue
                for conn, stamp, data in reader.messages(connections=conns):
                    yield BagMessage(conn.topic, conn.msgtype, stamp, bytes(data))
        except ReaderError as exc:
            raise InputError(f"{seg}: unreadable bag segment ({exc})") from None


def topics(root: str | Path) -> dict[str, int]:
    """Message count per topic of a recording."""
    counts: dict[str, int] = {}
    for seg in segments(root):
        try:
            with Reader(seg) as reader:
                for conn in reader.connections:
                    counts[conn.topic] = counts.get(conn.topic, 0) + conn.msgcount
        except ReaderError as exc:
            raise InputError(f"{seg}: unreadable bag segment ({exc})") from None
    return counts
