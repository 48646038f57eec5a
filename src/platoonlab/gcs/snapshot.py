"""What the page shows: one immutable picture of the platoon, serialisable to JSON.

A :class:`Snapshot` holds, at platform time ``t``, every vehicle (position, speed,
acceleration, gap, spacing error, mode, liveness), every V2V link (delay, loss, data age)
and the alarms derived from them. Pure data: built by a
:class:`~platoonlab.gcs.source.SnapshotSource`, pushed to the browsers by
:mod:`~platoonlab.gcs.app`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from platoonlab.modes import LOST, VehicleMode, mode_name

MODES = tuple(m.name for m in VehicleMode)
"""Page names of the modes (:class:`~platoonlab.modes.VehicleMode` names, the
``VehicleState.MODE_*`` constants); a vehicle the GCS no longer hears shows ``LOST``."""

__all__ = [
    "LOST",
    "MODES",
    "Alarm",
    "LinkView",
    "Snapshot",
    "Thresholds",
    "VehicleView",
    "mode_name",
]


@dataclass(frozen=True)
class VehicleView:
    """One vehicle as the GCS sees it; NaN where nothing was received."""

    index: int
    mode: str  # a VehicleMode name, or LOST
    alive: bool
    p: float  # position of the front bumper [m]
    v: float  # speed [m/s]
    a: float  # acceleration [m/s^2]
    u: float  # commanded acceleration [m/s^2]
    gap: float  # measured gap to the predecessor [m]
    spacing_error: float  # gap - (h v + d) [m] (DESIGN.md), negative = too close
    length: float  # vehicle length [m]
    heartbeat_age: float  # time since the last heartbeat [s, wall clock]
    dropped: int = 0  # forged + replayed + malformed messages this vehicle dropped
    alarm: str = ""  # the vehicle's own alarm (fault, missed deadlines, refused gains, ...)
    missed: int = 0  # control periods (10 Hz and 50 Hz loops) that started late


@dataclass(frozen=True)
class LinkView:
    """One V2V link ``sender -> receiver`` as reported by the receiver's LinkStats."""

    receiver: int
    sender: int
    delay: float  # send-to-receive delay of the newest beacon [s]
    delay_mean: float  # mean delay [s]
    loss: float  # lost / (received + lost) [-]
    age: float  # data age at the receiver [s, platform time]
    stale: bool  # age > comms.timeout


@dataclass(frozen=True)
class Alarm:
    """Something a person must look at: ``kind`` is ``lost``, ``vehicle`` (the vehicle's own
    alarm: fault, missed deadlines, refused gains, dropped messages), ``stale-link`` or
    ``gap``."""

    kind: str
    text: str


@dataclass(frozen=True)
class Thresholds:
    """When the page raises alarms."""

    gap_min: float = 1.0  # gaps below this [m] raise a ``gap`` alarm


@dataclass(frozen=True)
class Snapshot:
    """The platoon at platform time ``t`` [s]."""

    t: float
    source: str  # "live" or "replay"
    started: bool
    recording: bool
    vehicles: tuple[VehicleView, ...]
    links: tuple[LinkView, ...]
    gains: dict[str, float] = field(default_factory=dict)
    thresholds: Thresholds = Thresholds()
    replay: dict[str, Any] | None = None  # ReplayState fields when replaying

    @property
    def alarms(self) -> tuple[Alarm, ...]:
        """Lost vehicles, stale links and gaps below ``thresholds.gap_min``."""
        out: list[Alarm] = []
        for v in self.vehicles:
            if v.mode == LOST:
                silent = (
                    f"no heartbeat for {v.heartbeat_age:.1f} s"
                    if math.isfinite(v.heartbeat_age)
                    else "no heartbeat yet"
                )
                out.append(Alarm("lost", f"vehicle {v.index}: {silent}"))
            elif v.alarm:
                out.append(Alarm("vehicle", f"vehicle {v.index}: {v.alarm}"))
        for ln in self.links:
            if ln.stale:
                out.append(
                    Alarm("stale-link", f"link {ln.sender}→{ln.receiver}: data {ln.age:.2f} s old")
                )
        for v in self.vehicles:
            if math.isfinite(v.gap) and v.gap < self.thresholds.gap_min:
                out.append(
                    Alarm(
                        "gap",
                        f"vehicle {v.index}: gap {v.gap:.2f} m < {self.thresholds.gap_min:.2f} m",
                    )
                )
        return tuple(out)

    def vehicle(self, index: int) -> VehicleView:
        """The view of vehicle ``index``."""
        for v in self.vehicles:
            if v.index == index:
                return v
        raise KeyError(index)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (NaN and ±inf become ``None``)."""
        data = asdict(self)
        data["alarms"] = [asdict(a) for a in self.alarms]
        return _finite(data)  # type: ignore[no-any-return]


def _finite(value: Any) -> Any:
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_finite(v) for v in value]
    return value
