"""The recorder node: a thread that writes what the bus sends and receives into a bag.

Nodes never wait for the disk: :meth:`Recorder.write` only queues the message; the thread
writes it into a :class:`~platoonlab.io.bags.SegmentedWriter` and closes a segment every
``[runtime] bag_segment`` seconds even when nothing arrives, so a SIGKILL loses at most
that much. A recorder that cannot write (disk full, folder gone) stops, keeps the reason in
:attr:`Recorder.error` (one line) and drops what comes after; its process reads it and ends
the run (``platoonlab launch`` then exits non-zero with that line).
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path

from rosbags.rosbag2.errors import WriterError

from platoonlab.io.bags import SegmentedWriter

_STOP = None


class Recorder:
    """Records into ``root`` while :attr:`recording`; :meth:`start`/:meth:`stop` toggle it."""

    def __init__(self, root: str | Path | None, segment: float = 2.0) -> None:
        self.root = Path(root) if root is not None else None
        self.segment = segment
        self._queue: queue.SimpleQueue[tuple[str, str, bytes, int] | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self.count = 0
        self.error: str | None = None

    @property
    def recording(self) -> bool:
        return self._thread is not None

    def start(self) -> bool:
        """Start writing (a no-op when already recording or no folder is set)."""
        if self._thread is not None or self.root is None:
            return False
        self._thread = threading.Thread(target=self._run, name="recorder", daemon=True)
        self._thread.start()
        return True

    def stop(self) -> None:
        """Write what is queued, close the bag, end the thread."""
        if self._thread is None:
            return
        self._queue.put(_STOP)
        self._thread.join()
        self._thread = None

    def write(self, topic: str, msgtype: str, data: bytes, timestamp: int) -> None:
        """Queue one message (called from any thread; dropped when not recording)."""
        if self._thread is not None and self.error is None:
            self._queue.put((topic, msgtype, data, timestamp))

    def _run(self) -> None:
        try:
            self._write()
        except (OSError, WriterError) as exc:
            self.error = f"recorder: cannot write the bag {self.root} ({exc})"
            while True:  # drain, so that stop() does not wait on a full queue
                try:
                    if self._queue.get_nowait() is _STOP:
                        return
                except queue.Empty:
                    return

    def _write(self) -> None:
        assert self.root is not None
        with SegmentedWriter(self.root, self.segment) as writer:
            opened = time.monotonic()
            while True:
                try:
                    item = self._queue.get(timeout=min(0.2, self.segment))
                except queue.Empty:
                    item = ()  # type: ignore[assignment]
                if item is _STOP:
                    return
                if item:
                    writer.write(*item)
                    self.count += 1
                if time.monotonic() - opened >= self.segment:
                    writer.rotate()
                    opened = time.monotonic()
