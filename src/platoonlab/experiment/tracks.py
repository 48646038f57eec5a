"""What a recorded run is, independent of its file format: time series per vehicle and per link.

A :class:`Recording` holds, for every vehicle ``i`` (0 the leader), the samples of the
signals that were recorded -- ``p`` position [m], ``v`` speed [m/s], ``a`` acceleration
[m/s^2], ``u`` command (acceleration [m/s^2] or a speed set-point [m/s], see
``command_kind``), ``gap`` range to the predecessor's rear [m] -- each stamped in that
vehicle's own clock [s]; and, for every V2V link ``sender -> receiver``, the sequence
numbers with the send stamp (sender's clock) and the receive stamp (receiver's clock).

Series are sorted by time on construction, so messages recorded out of order are fine;
missing messages are simply absent samples.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

from platoonlab.errors import InputError

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

SIGNALS = ("p", "v", "a", "u", "gap")
"""Signal names of a vehicle track (see the module docstring for their units)."""

CommandKind = Literal["acceleration", "speed"]


@dataclass(frozen=True)
class Series:
    """Samples ``y`` at times ``t`` [s], sorted by time, finite, one sample per time."""

    t: FloatArray
    y: FloatArray

    @classmethod
    def build(cls, t: npt.ArrayLike, y: npt.ArrayLike) -> Series:
        """Sort by time, drop non-finite samples and repeated time stamps (first kept)."""
        tt = np.asarray(t, dtype=np.float64).ravel()
        yy = np.asarray(y, dtype=np.float64).ravel()
        if tt.shape != yy.shape:
            raise InputError(f"series: {tt.size} time stamps for {yy.size} values")
        ok = np.isfinite(tt) & np.isfinite(yy)
        tt, yy = tt[ok], yy[ok]
        order = np.argsort(tt, kind="stable")
        tt, yy = tt[order], yy[order]
        if tt.size > 1:
            keep = np.concatenate(([True], np.diff(tt) > 0))
            tt, yy = tt[keep], yy[keep]
        return cls(tt, yy)

    def __len__(self) -> int:
        return int(self.t.size)

    def shifted(self, offset: float) -> Series:
        """The same samples on a clock ``offset`` [s] behind (``t - offset``)."""
        return Series(self.t - offset, self.y)


@dataclass(frozen=True)
class VehicleTrack:
    """The recorded signals of one vehicle; absent signals are not in ``signals``."""

    index: int
    signals: Mapping[str, Series] = field(default_factory=dict)

    def get(self, name: str) -> Series | None:
        s = self.signals.get(name)
        return s if s is not None and len(s) > 0 else None

    def shifted(self, offset: float) -> VehicleTrack:
        return VehicleTrack(self.index, {k: s.shifted(offset) for k, s in self.signals.items()})

    @property
    def span(self) -> tuple[float, float] | None:
        """First and last time stamp over all signals [s], or None when empty."""
        ts = [s.t for s in self.signals.values() if len(s)]
        if not ts:
            return None
        return float(min(t[0] for t in ts)), float(max(t[-1] for t in ts))


@dataclass(frozen=True)
class LinkTrack:
    """V2V messages ``sender -> receiver``: in receive order, as recorded.

    ``sent`` is the sender's stamp [s] in the sender's clock, ``received`` the receive stamp
    [s] in the receiver's clock, ``seq`` the sender's sequence number.
    """

    sender: int
    receiver: int
    seq: IntArray
    sent: FloatArray
    received: FloatArray

    @classmethod
    def build(
        cls,
        sender: int,
        receiver: int,
        seq: npt.ArrayLike,
        sent: npt.ArrayLike,
        received: npt.ArrayLike,
    ) -> LinkTrack:
        s = np.asarray(seq, dtype=np.int64).ravel()
        tx = np.asarray(sent, dtype=np.float64).ravel()
        rx = np.asarray(received, dtype=np.float64).ravel()
        if not s.size == tx.size == rx.size:
            raise InputError(f"link {sender}->{receiver}: seq, sent and received differ in length")
        order = np.argsort(rx, kind="stable")
        return cls(sender, receiver, s[order], tx[order], rx[order])

    def __len__(self) -> int:
        return int(self.seq.size)

    def shifted(self, sender_offset: float, receiver_offset: float) -> LinkTrack:
        return LinkTrack(
            self.sender,
            self.receiver,
            self.seq,
            self.sent - sender_offset,
            self.received - receiver_offset,
        )


@dataclass(frozen=True)
class Recording:
    """A recorded run: one track per vehicle (leader first) and the V2V links."""

    vehicles: tuple[VehicleTrack, ...]
    links: Mapping[tuple[int, int], LinkTrack] = field(default_factory=dict)
    command_kind: CommandKind = "acceleration"
    source: str = ""
    notes: tuple[str, ...] = ()  # what the reader knows about the data (caveats)

    @property
    def n(self) -> int:
        return len(self.vehicles)

    def signal(self, i: int, name: str) -> Series | None:
        """Vehicle ``i``'s series ``name`` (one of :data:`SIGNALS`), None if not recorded."""
        return self.vehicles[i].get(name)

    def require(self, i: int, name: str) -> Series:
        s = self.signal(i, name)
        if s is None:
            where = f"{self.source}: " if self.source else ""
            raise InputError(f"{where}vehicle {i} has no recorded {_NAMES[name]}")
        return s

    def shifted(self, offsets: npt.ArrayLike) -> Recording:
        """Every vehicle's stamps moved onto the reference clock: ``t - offsets[i]`` [s]."""
        off = np.asarray(offsets, dtype=np.float64)
        return Recording(
            tuple(tr.shifted(float(off[tr.index])) for tr in self.vehicles),
            {
                k: ln.shifted(float(off[ln.sender]), float(off[ln.receiver]))
                for k, ln in self.links.items()
            },
            self.command_kind,
            self.source,
            self.notes,
        )

    @property
    def span(self) -> tuple[float, float]:
        spans = [s for tr in self.vehicles if (s := tr.span) is not None]
        if not spans:
            raise InputError(f"{self.source or 'recording'}: no samples")
        return min(s[0] for s in spans), max(s[1] for s in spans)


_NAMES = {
    "p": "position",
    "v": "speed",
    "a": "acceleration",
    "u": "command",
    "gap": "range",
}
