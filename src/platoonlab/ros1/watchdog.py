"""The bridge's safety watchdog: the speed it may send to the robot now, and why.

Robot-Python safe (Python 3.8, stdlib only). Pure: the caller passes the time, so the
state machine is tested without a clock. Times are the bridge's monotonic clock [s, wall].

=========  =========================================  ==========================
state      when                                       speed sent on ``cmd_vel``
=========  =========================================  ==========================
WAITING    no command from the vehicle process yet    0
ACTIVE     the newest command is at most ``timeout``  that command's speed
SILENT     the vehicle process or the bus went quiet  0 (until commands resume)
ESTOP      a GCS e-stop (latched until START)         0, sent at once
=========  =========================================  ==========================

With commands at the low-level rate (50 Hz) and the bridge re-sending every
``1 / rate``, a silent vehicle process is answered with zero speed no later than
``timeout + 1 / rate`` after its last command (0.15 s + 0.02 s by default, < 0.2 s).
"""

from __future__ import annotations

import enum
import math


class State(enum.IntEnum):
    """Watchdog state (the value is sent in ``RobotReading.watchdog``)."""

    WAITING = 0
    ACTIVE = 1
    SILENT = 2
    ESTOP = 3


class Watchdog:
    """Holds the newest speed command and zeroes it on silence or e-stop."""

    def __init__(self, timeout: float) -> None:
        if not timeout > 0:
            raise ValueError(f"watchdog timeout must be > 0 s, got {timeout!r}")
        self.timeout = timeout  # [s]
        self.speed = 0.0  # newest commanded speed [m/s]
        self.last: float | None = None  # monotonic time of the newest command [s]
        self.estopped = False

    def command(self, now: float, speed: float) -> None:
        """A speed command [m/s] arrived at ``now`` [s]."""
        self.speed = speed if math.isfinite(speed) else 0.0
        self.last = now

    def estop(self) -> None:
        """Latch the e-stop: zero speed until :meth:`release`."""
        self.estopped = True

    def release(self) -> None:
        """Clear the e-stop (a new START) and forget the old command."""
        self.estopped = False
        self.last = None
        self.speed = 0.0

    def state(self, now: float) -> State:
        if self.estopped:
            return State.ESTOP
        if self.last is None:
            return State.WAITING
        if now - self.last > self.timeout:
            return State.SILENT
        return State.ACTIVE

    def output(self, now: float) -> tuple[float, State]:
        """The speed to send now [m/s] and the state that decided it."""
        st = self.state(now)
        return (self.speed if st is State.ACTIVE else 0.0), st
