"""What the GCS shows: one immutable picture of the platoon, serialisable to JSON.

A :class:`Snapshot` holds, at wall-clock time ``stamp_ns`` and platform time ``t``, every
vehicle (position, speed, acceleration, gap, spacing error, mode, liveness, its own alarm),
every V2V link (delay, loss, data age) and the alarms derived from them. Pure data, built
by the one reducer :class:`~platoonlab.gcs.platoon.PlatoonModel` for the live platoon
(:class:`~platoonlab.gcs.backend.GcsBackend`) and for a replayed bag
(:class:`~platoonlab.gcs.replay.ReplaySource`) alike, and pushed to the browsers by
:mod:`~platoonlab.gcs.app` as :meth:`Snapshot.to_dict`.

Modes are :attr:`VehicleMode.label <platoonlab.modes.VehicleMode.label>` names
(``"cacc"``; the page prints them in capitals), and :data:`LOST` for a vehicle the GCS no
longer hears.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any

from platoonlab.modes import LOST as LOST_NAME
from platoonlab.modes import VehicleMode, mode_label

LOST = LOST_NAME.lower()
"""The GCS's label for a vehicle silent for ``runtime.heartbeat_timeout`` (no
:class:`~platoonlab.modes.VehicleMode` member: a vehicle never reports it)."""
MODES = tuple(m.name for m in VehicleMode)
"""The modes as the page prints them (:class:`~platoonlab.modes.VehicleMode` names, the
``VehicleState.MODE_*`` constants); a snapshot carries their labels (``m.name.lower()``),
or :data:`LOST`."""

__all__ = [
    "LOST",
    "MODES",
    "Alarm",
    "LinkView",
    "Snapshot",
    "Thresholds",
    "VehicleView",
    "mode_label",
]


@dataclass(frozen=True)
class VehicleView:
    """One vehicle as the GCS knows it; NaN where nothing was received.

    ``t, p, v, a, u`` and ``mode`` come from one message, the vehicle's newest beacon
    (``VehicleState``): ``u`` is the command its low-level stage applied (after limits,
    stop and e-stop braking), what the plant receives and the simulator's
    ``SimulationResult.u`` (``ControlCommand.u`` is the law's output, 0 while braking), and
    the mode is the one the vehicle ran at ``t``. ``gap`` and ``spacing_error`` come
    together from its newest ``ControlCommand``; ``started``, ``recording`` and liveness
    from its heartbeats; ``alarm`` and the missed deadlines from its ``VehicleStatus``;
    ``dropped`` from its ``LinkStats``; with ``[[maneuvers]]`` ``lane`` from the beacon and
    ``phase`` from the status.
    """

    index: int
    mode: str  # VehicleMode.label (idle, leader, cacc, ...), or LOST
    alive: bool
    t: float  # platform time of the newest beacon [s]
    p: float  # position of the front bumper [m]
    v: float  # speed [m/s]
    a: float  # acceleration [m/s^2]
    u: float  # applied command (the beacon's u) [m/s^2]
    gap: float  # measured gap to the predecessor [m]
    spacing_error: float  # gap - (h v + d) [m] (DESIGN.md), negative = too close
    length: float  # vehicle length [m]
    heartbeat_age: float  # time since the newest heartbeat arrived [s, wall clock]
    started: bool = False  # the newest heartbeat's flag: the scenario clock runs
    recording: bool = False  # the newest heartbeat's flag: the vehicle's recorder runs
    dropped: int = 0  # forged + replayed + malformed messages this vehicle dropped
    alarm: str = ""  # the vehicle's own alarm (VehicleStatus.alarm_text), "" when none
    controller_missed: int = 0  # high-level periods started more than half a period late
    lowlevel_missed: int = 0  # low-level periods started more than half a period late
    lane: int = 0  # the newest beacon's lane (0: the platoon's, 1: the adjacent one)
    phase: str = ""  # its maneuver phase (VehicleStatus.phase), "" without maneuvers


@dataclass(frozen=True)
class LinkView:
    """One V2V link ``sender -> receiver`` as reported by the receiver's LinkStats."""

    receiver: int
    sender: int
    delay: float  # send-to-receive delay of the newest beacon [s, wall clock]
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
    """The platoon at wall-clock time ``stamp_ns`` (a replay's: the recorded run's)."""

    stamp_ns: int  # when the snapshot was taken [ns, wall clock]
    t: float  # platform time of the newest beacon of any vehicle [s] (0 before any)
    source: str  # "live" or "replay"
    started: bool  # any vehicle's scenario clock runs (its newest heartbeat says so)
    recording: bool  # any live vehicle records
    vehicles: tuple[VehicleView, ...]
    links: tuple[LinkView, ...]  # sorted by (receiver, sender)
    gains: dict[str, float] = field(default_factory=dict)
    thresholds: Thresholds = Thresholds()
    replay: dict[str, Any] | None = None  # ReplaySource.state() when replaying

    @property
    def alarms(self) -> tuple[Alarm, ...]:
        """Lost vehicles, vehicles' own alarms, stale links and gaps below ``gap_min``."""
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

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dict with the alarms (NaN and ±inf become ``None``)."""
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
