"""Replay protection that always recovers: freshness plus the identities seen recently.

A message carries its sender's ``boot`` (random per process start), ``seq`` (counting from 1
within the boot) and send time ``stamp_ns``, all authenticated (:mod:`~.auth`). The window
accepts a message on a key expression when

1. it is fresh: ``|stamp_ns - now_ns| <= freshness`` (wall clock; hosts synchronised by
   NTP/PTP to well within ``freshness``), and
2. its ``(boot, seq)`` was not accepted before on that key expression.

Only the identities of accepted messages whose stamp is still fresh are remembered, each
until ``stamp_ns + freshness``: a replay of an older message fails (1), a replay of a recent
one fails (2). No state outlives ``2 freshness``, so no single message (a ``seq`` of
2^64 - 1, a stamp in the future) can block a sender for longer than that: there is no
"highest sequence number" to poison. At most ``capacity`` identities are remembered per key
expression (a sender at 50 Hz needs ``100 freshness``); beyond that new messages are refused
until old ones expire. Pure code: the caller passes times in.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

FRESHNESS = 2.0
"""Largest |send stamp - receive time| accepted [s, wall clock]."""
CAPACITY = 4096
"""Identities remembered per key expression."""


@dataclass
class ReplayWindow:
    """The recently accepted ``(boot, seq)`` per key expression (see the module docstring)."""

    freshness: float = FRESHNESS  # [s]
    capacity: int = CAPACITY
    _seen: dict[str, set[tuple[int, int]]] = field(default_factory=dict)
    _expiry: dict[str, list[tuple[int, int, int]]] = field(default_factory=dict)

    def _prune(self, key_expr: str, now_ns: int) -> set[tuple[int, int]]:
        seen = self._seen.setdefault(key_expr, set())
        heap = self._expiry.setdefault(key_expr, [])
        while heap and heap[0][0] < now_ns:
            _, boot, seq = heapq.heappop(heap)
            seen.discard((boot, seq))
        return seen

    def accept(self, key_expr: str, boot: int, seq: int, stamp_ns: int, now_ns: int) -> bool:
        """True (and remembered) when the message is fresh and new."""
        span = round(self.freshness * 1e9)
        if abs(stamp_ns - now_ns) > span:
            return False
        seen = self._prune(key_expr, now_ns)
        ident = (boot, seq)
        if ident in seen or len(seen) >= self.capacity:
            return False
        seen.add(ident)
        heapq.heappush(self._expiry[key_expr], (stamp_ns + span, boot, seq))
        return True

    def remembered(self, key_expr: str) -> int:
        """How many identities are remembered on ``key_expr`` now."""
        return len(self._seen.get(key_expr, ()))
