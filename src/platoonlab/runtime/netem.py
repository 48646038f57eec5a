"""Network emulation and link measurement of the v2v node (receiver side, per link).

For the link ``sender -> receiver`` the effective parameters are ``[comms]`` with its
``[[comms.links]]`` override, merged as the simulator merges them
(:class:`platoonlab.comms.channel.LinkParams`). A beacon sent at platform time ``t_s`` is
dropped by the link's registered loss model and otherwise held until ``t_s + Δ + jitter``
(platform time), so the controller sees the configured communication delay Δ (eq.
``control_input_with_uniform_delay``) on top of which the real network adds its own,
measured, delay. Loss and jitter are the simulator's compiled draws on the same seed, link
index and packet counter (:class:`platoonlab.comms.channel.LinkChannel`): the n-th beacon
that arrives on a link meets the fate of the n-th packet of that link in a simulation.
Pure code: the caller passes times and distances in.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

from platoonlab.comms.channel import LinkChannel

MAX_HELD = 100_000
"""Beacons held on one link at most (a 10 Hz link with 10^4 s of delay); beyond, dropped."""
MAX_SEQ_GAP = 100_000
"""A sequence number this far from the previous one is a restart, not a loss."""


@dataclass
class Netem:
    """Loss decisions and release times of the beacons arriving on one link."""

    channel: LinkChannel  # the link's effective channel and its registered draws
    _held: list[tuple[float, int, Any]] = field(default_factory=list)
    _n: int = 0  # beacons offered: the packet counter of the draws

    def offer(self, t_sent: float, item: Any, distance: float = 0.0) -> bool:
        """Take a beacon sent at platform time ``t_sent`` over ``distance`` [m] (sender to
        receiver); False when it is dropped.

        A non-finite ``t_sent`` or ``distance`` is dropped too: its release time would
        never come, and a NaN in the heap would hold every later beacon back.
        """
        if not (math.isfinite(t_sent) and math.isfinite(distance)):
            return False
        counter = self._n
        self._n += 1
        if self.channel.lost(counter, distance) or len(self._held) >= MAX_HELD:
            return False
        release = t_sent + self.channel.delay(counter)
        if not math.isfinite(release):
            return False
        heapq.heappush(self._held, (release, counter, item))
        return True

    def release(self, t: float) -> list[Any]:
        """The beacons whose emulated delay is over at platform time ``t``, oldest first."""
        out = []
        while self._held and self._held[0][0] <= t:
            out.append(heapq.heappop(self._held)[2])
        return out


@dataclass
class LinkMonitor:
    """Received / lost beacons and the send-to-receive delay of one link (wall clock)."""

    sender: int
    received: int = 0
    lost: int = 0
    last_seq: int | None = None
    delay_last: float = float("nan")
    delay_sum: float = 0.0
    delay_max: float = 0.0

    def arrived(self, seq: int, delay: float) -> None:
        """Account for beacon ``seq`` that took ``delay`` [s] on the network."""
        last = self.last_seq
        if last is not None and last + 1 < seq <= last + MAX_SEQ_GAP:
            self.lost += seq - last - 1
        if last is None or seq > last or seq < last - MAX_SEQ_GAP or seq > last + MAX_SEQ_GAP:
            self.last_seq = seq  # newer, or a restart (a new boot counts from 1 again)
        self.received += 1
        self.delay_last = delay
        self.delay_sum += delay
        self.delay_max = max(self.delay_max, delay)

    def dropped(self) -> None:
        """A beacon arrived but the emulated channel lost it."""
        self.received -= 1
        self.lost += 1

    @property
    def loss(self) -> float:
        total = self.received + self.lost
        return self.lost / total if total else 0.0

    @property
    def delay_mean(self) -> float:
        return self.delay_sum / self.received if self.received else float("nan")
