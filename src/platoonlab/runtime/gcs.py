"""The GCS backend: the platoon's live snapshot and the commands to it, as a Python API.

:class:`GcsBackend` subscribes to every vehicle's state, command, link statistics and
heartbeat, keeps the newest :class:`PlatoonSnapshot`, notices a vehicle whose heartbeats
stop for ``[runtime] heartbeat_timeout`` (mode ``lost``) and sends signed GCS commands.
A web front end wraps it::

    backend = GcsBackend(config, bus)
    backend.snapshot()                    # PlatoonSnapshot (to_dict() is JSON-ready)
    backend.command("estop")              # or start, stop, record_start, record_stop
    backend.set_gains({"kp": 0.2}, target=2)   # checked first: ConfigError, nothing sent
    backend.command("record_start")       # also this process's own recorder, if given
    remove = backend.on_update(callback)  # callback(snapshot) from the bus thread
    queue = backend.queue(loop)           # an asyncio.Queue fed with snapshots

Updates are throttled to ``update_rate`` [Hz, wall clock].

Run-time gains are bounded here, before anything is signed (:func:`check_gains`): every
value finite, inside the controller schema's bounds (``kp > 0``, ``kv >= 0``, ...) and
below :data:`GAIN_MAX`, and the whole platoon with the new gains internally stable by the
exact analysis (:func:`platoonlab.analysis.platoon_stability.stability` of the
interconnection, as ``platoonlab analyze`` reports it) at the configured delay. A refused
change raises :class:`~platoonlab.errors.ConfigError` with the reason and sends nothing.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import math
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

from pydantic import BaseModel, ValidationError

from platoonlab.analysis.interconnection import build
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import Config, format_validation
from platoonlab.errors import AnalysisError, ConfigError
from platoonlab.io import msgs
from platoonlab.modes import mode_label
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import wall_ns
from platoonlab.runtime.recorder import Recorder

COMMANDS = {
    name.lower(): msgs.constant("GcsCommand", name)
    for name in ("START", "STOP", "ESTOP", "RECORD_START", "RECORD_STOP", "SET_GAINS")
}
START_LEAD = 0.5
"""START puts platform time zero this far in the future [s, wall clock]."""
GAIN_MAX = {"kp": 10.0, "kv": 10.0, "ka": 10.0}
"""Largest value of each gain the GCS sends at run time: kp [1/s^2], kv [1/s], ka [-].

Two orders of magnitude above the paper's experiment gains (kp 0.1-0.2, kv 0.61, ka 0.41,
table ``two_pf_parameters``, ``examples/paper_tpf.toml``); the lower bounds are the
controller schema's (:class:`~platoonlab.control.params.LinearGains`). A gain without an
entry cannot be changed at run time. (A ``[controller]`` table of run-time ranges in the
config would replace this one.)"""


@dataclass(frozen=True)
class LinkView:
    """One link ``sender -> receiver`` as its receiver reports it."""

    sender: int
    receiver: int
    delay: float  # newest send-to-receive delay [s, wall clock]
    delay_mean: float  # [s]
    loss: float  # [-]
    age: float  # data age at the receiver [s, platform time]
    stale: bool


@dataclass(frozen=True)
class VehicleView:
    """The newest known state of one vehicle.

    ``t, p, v, a, u`` come from the newest beacon (``VehicleState``), ``mode`` from the
    newest beacon, command or heartbeat (as replay reads it): ``u`` is
    the command the low-level stage applied (after limits, stop and e-stop braking), what
    the plant receives and the simulator's ``SimulationResult.u``; ``ControlCommand.u`` is
    the controller's output, 0 while braking. ``started`` is the newest heartbeat's flag
    (the vehicle's scenario clock runs), ``recording`` its recorder. Replay shows the
    same quantities (:class:`platoonlab.gcs.view.PlatoonView`).
    """

    index: int
    t: float = math.nan  # platform time of the newest state [s]
    p: float = math.nan  # [m]
    v: float = math.nan  # [m/s]
    a: float = math.nan  # [m/s^2]
    u: float = math.nan  # applied command (the beacon's u) [m/s^2]
    gap: float = math.nan  # measured gap [m]
    spacing_error: float = math.nan  # gap - (h v + d) [m]
    mode: str = "lost"  # VehicleMode.label (idle, leader, cacc, ...), or lost
    alive: bool = False
    heartbeat_age: float = math.inf  # [s, wall clock]
    started: bool = False  # the heartbeat's started: the scenario clock runs
    recording: bool = False
    dropped: int = 0  # forged + replayed + malformed messages this vehicle dropped
    alarm: str = ""  # the vehicle's own alarm now (VehicleStatus.alarm_text), "" when none
    controller_missed: int = 0  # high-level periods started more than half a period late
    lowlevel_missed: int = 0  # low-level periods started more than half a period late


@dataclass(frozen=True)
class PlatoonSnapshot:
    """The platoon as the GCS sees it at wall-clock time ``stamp_ns``."""

    stamp_ns: int
    vehicles: tuple[VehicleView, ...]
    links: tuple[LinkView, ...]

    def to_dict(self) -> dict[str, Any]:
        def clean(x: Any) -> Any:
            if isinstance(x, float) and not math.isfinite(x):
                return None
            if isinstance(x, dict):
                return {k: clean(v) for k, v in x.items()}
            if isinstance(x, list | tuple):
                return [clean(v) for v in x]
            return x

        out: dict[str, Any] = clean(asdict(self))
        return out


@dataclass
class _State:
    vehicles: list[VehicleView]
    heartbeat_ns: list[int | None]
    links: dict[tuple[int, int], LinkView] = field(default_factory=dict)


class GcsBackend:
    """The GCS core over a :class:`~platoonlab.runtime.bus.Bus` (see the module docstring)."""

    def __init__(
        self,
        config: Config,
        bus: Bus,
        update_rate: float = 10.0,
        recorder: Recorder | None = None,
    ) -> None:
        self.config = config
        self.bus = bus
        self.recorder = recorder
        self.pid = config.runtime.platoon_id
        self.timeout_ns = round(config.runtime.heartbeat_timeout * 1e9)
        n = config.n
        self._lock = threading.Lock()
        self._push_lock = threading.Lock()
        self._state = _State([VehicleView(i) for i in range(n)], [None] * n)
        self._listeners: list[Callable[[PlatoonSnapshot], None]] = []
        self._period_ns = round(1e9 / update_rate)
        self._last_push = 0
        self.gains = [v.gains for v in config.vehicles]
        for topic in ("state", "cmd", "links", "heartbeat", "status"):
            bus.subscribe(keys.vehicles(self.pid, topic), self._rx)

    # ------------------------------------------------------------------ in
    def _rx(self, rec: Received) -> None:
        i = rec.vehicle
        if i is None or not 0 <= i < self.config.n:
            return
        m = rec.msg
        with self._lock:
            st = self._state
            view = st.vehicles[i]
            if rec.topic == "heartbeat":
                st.heartbeat_ns[i] = rec.rx_ns
                view = replace(
                    view,
                    recording=bool(m.recording),
                    started=bool(m.started),
                    mode=mode_label(m.mode),
                )
            elif rec.topic == "state":
                # u: the beacon's applied command (see VehicleView.u)
                view = replace(view, t=m.t, p=m.p, v=m.v, a=m.a, u=m.u, mode=mode_label(m.mode))
            elif rec.topic == "cmd":
                view = replace(
                    view, gap=m.gap, spacing_error=m.spacing_error, mode=mode_label(m.mode)
                )
            elif rec.topic == "status":
                view = replace(
                    view,
                    alarm=str(m.alarm_text) if int(m.alarm) else "",
                    controller_missed=int(m.controller_missed),
                    lowlevel_missed=int(m.lowlevel_missed),
                )
            elif rec.topic == "links":
                view = replace(view, dropped=int(m.forged + m.replayed + m.malformed))
                for ln in m.links:
                    st.links[(int(ln.sender), i)] = LinkView(
                        int(ln.sender), i, ln.delay_last, ln.delay_mean, ln.loss, ln.age, ln.stale
                    )
            st.vehicles[i] = view
        if not self._listeners:
            return
        # One pusher at a time, so that listeners see snapshots in order.
        with self._push_lock:
            now = wall_ns()
            if now - self._last_push < self._period_ns:
                return
            self._last_push = now
            snap = self.snapshot()
            for cb in list(self._listeners):
                cb(snap)

    # ------------------------------------------------------------------ out
    def snapshot(self) -> PlatoonSnapshot:
        """The newest platoon state; vehicles silent for ``heartbeat_timeout`` are lost."""
        now = wall_ns()
        with self._lock:
            views = []
            for view, hb in zip(self._state.vehicles, self._state.heartbeat_ns, strict=True):
                age = (now - hb) * 1e-9 if hb is not None else math.inf
                alive = hb is not None and now - hb <= self.timeout_ns
                views.append(
                    replace(
                        view, heartbeat_age=age, alive=alive, mode=view.mode if alive else "lost"
                    )
                )
            links = tuple(sorted(self._state.links.values(), key=lambda x: (x.receiver, x.sender)))
        return PlatoonSnapshot(now, tuple(views), links)

    def alive(self) -> list[bool]:
        """Which vehicles sent a heartbeat within ``heartbeat_timeout``."""
        return [v.alive for v in self.snapshot().vehicles]

    def wait_alive(self, timeout: float) -> bool:
        """Wait until every vehicle is alive (wall-clock ``timeout`` [s])."""
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if all(self.alive()):
                return True
            time.sleep(0.05)
        return False

    def on_update(self, callback: Callable[[PlatoonSnapshot], None]) -> Callable[[], None]:
        """Call ``callback(snapshot)`` on updates (from the bus thread); returns a remover."""
        self._listeners.append(callback)
        return lambda: self._listeners.remove(callback)

    def queue(self, loop: asyncio.AbstractEventLoop, maxsize: int = 16) -> asyncio.Queue[Any]:
        """An asyncio queue of snapshots for ``loop`` (the oldest is dropped when full)."""
        q: asyncio.Queue[Any] = asyncio.Queue(maxsize=maxsize)

        def put(snap: PlatoonSnapshot) -> None:
            if q.full():
                q.get_nowait()
            q.put_nowait(snap)

        def push(snap: PlatoonSnapshot) -> None:
            loop.call_soon_threadsafe(put, snap)

        self.on_update(push)
        return q

    def command(self, name: str, target: int = -1, *, t0_ns: int | None = None) -> Any:
        """Send ``start``, ``stop``, ``estop``, ``record_start`` or ``record_stop``."""
        if name not in COMMANDS or name == "set_gains":
            known = ", ".join(k for k in COMMANDS if k != "set_gains")
            raise ConfigError(f"command: unknown GCS command {name!r} (known: {known})")
        self._check_target(target)
        if name == "start" and t0_ns is None:
            t0_ns = wall_ns() + round(START_LEAD * 1e9)
        if self.recorder is not None and target == -1:
            if name == "record_start":
                self.recorder.start()
            elif name == "record_stop":
                msg = self._send(COMMANDS[name], target, 0, "")
                self.recorder.stop()
                return msg
        return self._send(COMMANDS[name], target, t0_ns or 0, "")

    def set_gains(self, gains: dict[str, Any], target: int = -1) -> Any:
        """Check ``gains`` (:func:`check_gains`) and send them to ``target`` (-1: every vehicle).

        Raises :class:`ConfigError` with the reason, and sends nothing, when a value is
        not finite, out of its range, or leaves the platoon internally unstable.
        """
        self._check_target(target)
        checked = check_gains(self.config, self.gains, gains, target)
        sent = {k: getattr(next(iter(checked.values())), k) for k in gains}
        msg = self._send(COMMANDS["set_gains"], target, 0, json.dumps(sent))
        for i, g in checked.items():
            self.gains[i] = g
        return msg

    def _check_target(self, target: int) -> None:
        if target != -1 and not 0 <= target < self.config.n:
            raise ConfigError(f"target: must be -1 or 0..{self.config.n - 1}, got {target}")

    def _send(self, command: int, target: int, t0_ns: int, gains_json: str) -> Any:
        return self.bus.send(
            keys.gcs_command(self.pid),
            "GcsCommand",
            command=command,
            target=target,
            t0_ns=t0_ns,
            gains_json=gains_json,
        )


def check_gains(
    config: Config, current: list[Any], gains: dict[str, Any], target: int = -1
) -> dict[int, BaseModel]:
    """The validated gains of every vehicle ``gains`` would change (``target`` -1: all).

    ``current`` holds each vehicle's gains now. In order, each refusal a
    :class:`ConfigError` naming the gain: a value that is not finite; a gain the controller
    does not have, or outside its schema's bounds; above :data:`GAIN_MAX` (or without an
    entry there); a platoon that the exact analysis finds not internally stable with the
    new gains at the configured delay Δ (or a law it does not cover).
    """
    if not gains:
        raise ConfigError("gains: give at least one gain")
    for name, value in gains.items():
        if isinstance(value, int | float) and not math.isfinite(value):
            raise ConfigError(f"controller.{name}: must be finite, got {value!r}")
    cls = config.controller_cls
    targets = range(config.n) if target == -1 else (target,)
    checked: dict[int, BaseModel] = {}
    for i in targets:
        try:
            checked[i] = cls.Params.model_validate({**current[i].model_dump(), **gains})
        except ValidationError as exc:
            raise format_validation(exc, "controller") from None
    sample = next(iter(checked.values()))
    for name in gains:
        top = GAIN_MAX.get(name)
        if top is None:
            raise ConfigError(f"controller.{name}: cannot be changed at run time")
        value = float(getattr(sample, name))
        if value > top:
            raise ConfigError(f"controller.{name}: must be <= {top:g} at run time, got {value:g}")
    _check_stable(config, current, checked, f"with {_listed(gains)} on {_who(target)}")
    return checked


def _listed(gains: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in gains.items())


def _who(target: int) -> str:
    return "every vehicle" if target == -1 else f"vehicle {target}"


def _check_stable(
    config: Config, current: list[Any], checked: dict[int, BaseModel], change: str
) -> None:
    """Refuse gains with which the whole platoon is not internally stable (exact, at Δ)."""
    new = [checked.get(i, current[i]) for i in range(config.n)]
    vehicles = tuple(
        dataclasses.replace(v, gains=g) for v, g in zip(config.vehicles, new, strict=True)
    )
    try:
        verdict = stability(build(dataclasses.replace(config, vehicles=vehicles)))
    except AnalysisError as exc:
        raise ConfigError(
            f"gains: run-time changes need the exact stability analysis, which refuses: {exc}"
        ) from None
    if verdict.stable:
        return
    if verdict.root_at_origin:
        why = "a root at s = 0"
    else:
        why = f"{verdict.rhp} roots in the right half-plane"
    raise ConfigError(
        f"gains: {change} the platoon is not internally stable"
        f" (exact analysis at delay {config.delay:g} s: {why}); nothing sent"
    )
