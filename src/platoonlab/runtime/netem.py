"""Network emulation and link measurement of the v2v node (receiver side, per link).

For the link ``sender -> receiver`` the effective parameters are ``[comms]`` with its
``[[comms.links]]`` override, merged as the simulator merges them
(:class:`platoonlab.comms.channel.LinkParams`). A beacon sent at platform time ``t_s`` is
dropped with the link's loss model (Bernoulli ``loss``, or Gilbert-Elliott per packet)
and otherwise held until ``t_s + delay + jitter`` (platform time), so the controller sees
the configured communication delay Δ (eq. ``control_input_with_uniform_delay``) on top
of which the real network adds its own, measured, delay. Pure code: the caller passes times in.
"""

from __future__ import annotations

import heapq
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from platoonlab.comms.channel import LinkParams

MAX_HELD = 100_000
"""Beacons held on one link at most (a 10 Hz link with 10^4 s of delay); beyond, dropped."""
MAX_SEQ_GAP = 100_000
"""A sequence number this far from the previous one is a restart, not a loss."""


def _jitter(jitter: Any, rng: np.random.Generator) -> float:
    if jitter is None:
        return 0.0
    if jitter.dist == "uniform":
        return float(rng.uniform(0.0, jitter.max))
    if jitter.dist == "normal":
        return float(rng.normal(0.0, jitter.std))
    return float(rng.exponential(jitter.mean))


@dataclass
class Netem:
    """Loss decisions and release times of the beacons arriving on one link."""

    model: LinkParams  # the link's effective channel (LinkParams.between)
    rng: np.random.Generator
    bad: bool = False
    _held: list[tuple[float, int, Any]] = field(default_factory=list)
    _n: int = 0

    def lost(self) -> bool:
        """Draw whether the next packet is lost."""
        m = self.model
        if m.loss_model == "gilbert-elliott" and m.gilbert_elliott is not None:
            ge = m.gilbert_elliott
            flip = self.rng.random() < (ge.p_bg if self.bad else ge.p_gb)
            self.bad = self.bad != flip
            return bool(self.rng.random() < (ge.loss_bad if self.bad else ge.loss_good))
        return bool(self.rng.random() < m.loss)

    def offer(self, t_sent: float, item: Any) -> bool:
        """Take a beacon sent at platform time ``t_sent``; False when it is dropped.

        A non-finite ``t_sent`` is dropped too: its release time would never come, and a
        NaN in the heap would hold every later beacon back.
        """
        if not math.isfinite(t_sent) or self.lost() or len(self._held) >= MAX_HELD:
            return False
        release = t_sent + max(0.0, self.model.delay + _jitter(self.model.jitter, self.rng))
        if not math.isfinite(release):
            return False
        heapq.heappush(self._held, (release, self._n, item))
        self._n += 1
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
