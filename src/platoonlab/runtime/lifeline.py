"""A vehicle notices that its launcher or its GCS is gone, and stops safely on its own.

Two independent signs, whichever comes first:

* **parent death** (Linux): ``prctl(PR_SET_PDEATHSIG, SIGHUP)`` through ctypes asks the
  kernel to send SIGHUP when the launcher dies, SIGKILL included; and the parent pid is
  polled on every heartbeat tick (:meth:`Lifeline.gone`), for the window before ``prctl``
  took effect and for other systems. Only for vehicles started by ``platoonlab launch``
  (it passes its pid in :data:`LAUNCHER_ENV`);
* **GCS silence**: once a GCS heartbeat (``gcs/heartbeat``, sent by ``platoonlab launch``
  every ``[runtime] heartbeat_period``) was received, none for ``[runtime] gcs_timeout``
  (10 s by default: a GCS host that is late by a second under load must not stop the
  platoon; the launcher's death is noticed at once by the first sign).

Then the vehicle brakes to rest with ``[runtime] brake_decel`` (a GCS STOP) and exits once
at rest. Bound: it exits at most ``gcs_timeout + v / brake_decel / time_scale +``
:data:`EXIT_MARGIN` seconds (wall clock) after the launcher died, ``v`` its speed then; and
never later than :data:`SAFE_STOP_LIMIT` after it noticed, whatever the plant does.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
import signal
import sys
import time
from dataclasses import dataclass

LAUNCHER_ENV = "PLATOONLAB_LAUNCHER_PID"
"""Environment variable holding the launcher's pid (set by ``platoonlab launch``)."""
PR_SET_PDEATHSIG = 1
"""``prctl`` option (linux/prctl.h)."""
EXIT_MARGIN = 2.0
"""Time to close the bus and the bag after coming to rest [s, wall clock]."""
SAFE_STOP_LIMIT = 30.0
"""Longest a vehicle brakes on its own before it exits anyway [s, wall clock]."""


def set_parent_death_signal(sig: int = signal.SIGHUP) -> bool:
    """Ask Linux to send ``sig`` to this process when its parent dies; False elsewhere."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
        return bool(libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0)
    except (OSError, AttributeError):
        return False


@dataclass
class Lifeline:
    """Watches the launcher (``parent`` pid, or None) and the GCS heartbeat."""

    parent: int | None
    timeout: float  # GCS heartbeat timeout [s, wall clock]
    gcs_seen_ns: int | None = None
    reason: str | None = None
    noticed: float | None = None  # time.monotonic() when it noticed

    @classmethod
    def from_env(cls, timeout: float) -> Lifeline:
        """The lifeline of a vehicle process; sets the parent-death signal when launched."""
        text = os.environ.get(LAUNCHER_ENV, "")
        parent = int(text) if text.isdigit() else None
        if parent is not None:
            set_parent_death_signal()
        return cls(parent, timeout)

    def gcs_alive(self, now_ns: int) -> None:
        """A GCS heartbeat arrived at ``now_ns``."""
        self.gcs_seen_ns = now_ns

    def lost(self, why: str) -> None:
        """Note that the launcher or the GCS is gone (the first reason is kept)."""
        if self.reason is None:
            self.reason = why
            self.noticed = time.monotonic()

    def gone(self, now_ns: int) -> str | None:
        """Why the vehicle is on its own now (None while the launcher and GCS are there)."""
        if self.reason is None:
            if self.parent is not None and os.getppid() != self.parent:
                self.lost(f"launcher (pid {self.parent}) is gone")
            elif self.gcs_seen_ns is not None and (now_ns - self.gcs_seen_ns) * 1e-9 > self.timeout:
                self.lost(f"no GCS heartbeat for {self.timeout:g} s")
        return self.reason

    def overdue(self) -> bool:
        """True once the vehicle has braked on its own for :data:`SAFE_STOP_LIMIT`."""
        return self.noticed is not None and time.monotonic() - self.noticed > SAFE_STOP_LIMIT
