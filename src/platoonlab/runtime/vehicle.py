"""A vehicle process: the nodes of one vehicle, each at its own rate, over one Zenoh session.

Nodes (fig. ``system_achitecture_diagram``), run by one :class:`~.scheduler.Scheduler`:

``lowlevel`` (``lowlevel.rate``, 50 Hz)
    *plant* (``adapter.step``), *sensors* (``adapter.read``), *fusion* (Kalman filter), then
    the low-level loop proper: the controller's command, or the stop / e-stop override, with
    the jerk and acceleration limits, out to the adapter.
``controller`` (``controller.rate``, 10 Hz when unset)
    builds the view arrays exactly as the simulator does (own entries from fusion, delayed
    by Δ when ``controller.delay_own_state``; neighbours' from their newest delivered
    beacon) and calls the controller's Numba ``law``; the leader follows ``u_0(t)``
    (:class:`~.controller.Supervisor`, pure).
``v2v`` (``comms.rate``, the controller rate when unset)
    sends the beacon; arriving beacons pass the link's emulated loss and delay
    (:mod:`~.netem`) and are measured per link; ``links`` sends the statistics at 1 Hz.
``heartbeat`` (``runtime.heartbeat_period``); the *recorder* is a thread (:mod:`~.recorder`).

Maneuvers (``[[maneuvers]]``): at each controller tick, before the law, the vehicle's
agent (:mod:`~.maneuver`: the protocol's messages over the bus, validated, delivered after
Δ) ticks on the fused own state, the raw range reading and the held beacons; its lane goes
to the adapter (lane-aware range sensing, the lane in the truth), its weights, extra gaps,
link mask, override and trust to the :class:`~.supervisor.Supervisor` (:class:`~.supervisor.
Steering`). The lane is in the beacon, the lane and the agent's phase in the status;
messages in and out, phase changes and refused messages are events.

Modes and faults: a follower whose neighbour data is older than ``comms.timeout`` (or
missing) falls back to the ``[fallback]`` controller (ACC) on its range sensor; with the
range sensor lost too it brakes to a stop (``runtime.brake_decel``). GCS STOP brakes to a
stop, ESTOP brakes with ``runtime.estop_decel`` from the next low-level tick (well within one
control period) and is latched (a new START does not clear it; relaunch).

What a vehicle takes in is checked: every message by the bus (:mod:`~.auth`: sender, MAC,
size, freshness, replays); every beacon against its sender's physical bounds and last state
(:mod:`~.validate`: refused ones are dropped and counted per sender); every SET_GAINS against
the run-time ranges and the exact analysis (:mod:`~.gains`, on a worker thread, so the
loops never wait for it: refused ones leave an event, a log line and an alarm). The
low-level stage never passes on a non-finite or out-of-limit command: a non-finite input
(estimate, command) latches mode ``FAULT``, which brakes with ``runtime.brake_decel``
through the jerk and acceleration limits (:func:`platoonlab.model.limits.limit_command`),
with an event, a log line and the alarm in ``status`` and the heartbeat's mode. Without
declared ``accel_limits`` the output stays within ±:data:`~.validate.MAX_ACCEL`.

Status (``vehicle/<i>/status``, 1 Hz): alarm, missed deadlines of the 10 Hz and 50 Hz loops,
gain changes, and per sender what was accepted and dropped. A vehicle started by
``platoonlab launch`` stops safely and exits on its own when the launcher or the GCS is gone
(:mod:`~.lifeline`, which states the time bound).

Entry point: ``python -m platoonlab.runtime.vehicle CONFIG INDEX --listen EP --connect EP
... [--bag DIR] [--record]`` (what ``platoonlab launch`` runs), or :func:`main`.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import queue
import signal
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from platoonlab.comms.channel import LinkChannel, LinkParams
from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.interrupt import SignalStop, StopRequest
from platoonlab.io import msgs
from platoonlab.model.limits import limit_command
from platoonlab.modes import VehicleMode
from platoonlab.redact import redact_text
from platoonlab.runtime import keys
from platoonlab.runtime.adapter import HardwareAdapter, open_adapter
from platoonlab.runtime.auth import resolve_keyring
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock
from platoonlab.runtime.fusion import Estimate, Fusion
from platoonlab.runtime.gains import GainsRefusedError, PlatoonGains, Verdict, parse_update
from platoonlab.runtime.lifeline import LAUNCHER_ENV, Lifeline
from platoonlab.runtime.maneuver import ManeuverNode, observation
from platoonlab.runtime.netem import LinkMonitor, Netem
from platoonlab.runtime.recorder import Recorder
from platoonlab.runtime.scheduler import LoopStats, Scheduler, Task, loop_stats
from platoonlab.runtime.supervisor import (
    STOPPED_SPEED,
    Beacon,
    Steering,
    Supervisor,
    beacon_rate,
    control_rate,
)
from platoonlab.runtime.validate import MAX_ACCEL, Bounds, State, StateCheck
from platoonlab.runtime.world import initial_world, plan_of, topology_of, traffic_count

CMD = {
    name: msgs.constant("GcsCommand", name)
    for name in ("START", "STOP", "ESTOP", "RECORD_START", "RECORD_STOP", "SET_GAINS")
}
LINKS_PERIOD = 1.0
"""Period of the link statistics and of the status [s, platform time]."""
ALARM = {
    name: msgs.constant("VehicleStatus", f"ALARM_{name}")
    for name in ("NONE", "FAULT", "DEADLINE", "GAINS_REFUSED", "INVALID", "SAFETY", "GAP_CHECK")
}
MAX_EVENTS = 10_000
"""Events kept for summary.json (the oldest are dropped beyond)."""


class RunError(PlatoonlabError, RuntimeError):
    """A vehicle process had to end its run (its recorder failed)."""

    exit_code = 3


RECORDER_EXIT = RunError.exit_code
"""Exit status of a vehicle whose recorder failed (``platoonlab launch`` reports it)."""
SWITCH_INTERVAL = 5e-4
"""GIL switch interval of a vehicle process [s] (CPython's default is 5 ms)."""


class Vehicle:
    """The nodes of vehicle ``index`` (see the module docstring)."""

    def __init__(
        self,
        config: Config,
        index: int,
        bus: Bus,
        recorder: Recorder,
        adapter_factory: Callable[[Config, int, Bus, PlatformClock], HardwareAdapter] | None = None,
    ) -> None:
        self.config = config
        self.i = index
        self.n = config.n
        self.bus = bus
        self.recorder = recorder
        rt = config.runtime
        self.pid = rt.platoon_id
        self.clock = PlatformClock(scale=rt.time_scale)
        factory = adapter_factory or open_adapter
        self.adapter = factory(config, index, bus, self.clock)
        veh = config.vehicles[index]
        self.veh = veh
        pos, _, lanes = initial_world(config)
        self.p0 = float(pos[index])
        self.lane = lanes[index]
        s = config.sensors
        self.fusion = Fusion(s.speed_noise, s.accel_noise, s.gap_noise)
        self.estimate = Estimate(0.0, self.p0, 0.0, 0.0, math.nan, math.nan)
        self.history: collections.deque[Estimate] = collections.deque(maxlen=4096)
        self.ctrl = Supervisor(config, index)
        self.nbrs = self.ctrl.nbrs
        self.timeout = self.ctrl.timeout
        # V2V.
        # The simulator's link index of j -> index, the stream of the link's draws.
        link_index = {lk: k for k, lk in enumerate(topology_of(config).links())}
        self.netem = {
            int(j): Netem(
                LinkChannel(
                    LinkParams.between(config.comms, int(j), index),
                    config.comms.seed,
                    link_index[int(j), index],
                    config.sim.dt,
                )
            )
            for j in self.nbrs
        }
        self.monitors = {int(j): LinkMonitor(int(j)) for j in self.nbrs}
        self.checks = {int(j): StateCheck(Bounds.of(config, int(j))) for j in self.nbrs}
        self.newest: dict[int, Beacon] = {}
        self._inbox: collections.deque[Received] = collections.deque(maxlen=4096)
        # Low-level limits: declared, else the physical bound; jerk per second.
        lim = self.veh.accel_limits
        self.acc_lo, self.acc_hi = lim if lim is not None else (-MAX_ACCEL, MAX_ACCEL)
        self.jerk = config.lowlevel.jerk_limit
        # Run-time gains: checked on a worker thread, applied by the controller tick.
        self.platoon_gains = PlatoonGains(config)
        self._gain_jobs: queue.Queue[tuple[str, list[int]] | None] = queue.Queue(maxsize=8)
        self._gain_results: collections.deque[tuple[str, Verdict | str, list[int]]] = (
            collections.deque()
        )
        self._gain_worker = threading.Thread(target=self._check_gains, daemon=True)
        self._gain_worker.start()
        self.gains_accepted = 0
        self.gains_refused = 0
        self.fault: str | None = None
        self.alarm = (ALARM["NONE"], "")
        self.raw_gap = math.nan  # the newest range reading [m]
        self.condemned: tuple[str, ...] = ()  # what the gap check has condemned
        self._safety_acting = False
        self.lifeline = Lifeline.from_env(config.runtime.gcs_timeout)
        self.failure: str | None = None
        self._stop: StopRequest = threading.Event()
        self.tasks: dict[str, Task] = {}
        self._dropped_before = 0
        self._missed_before = 0
        # Mode and commands.
        self.mode = VehicleMode.IDLE
        self.stopping = False
        self.estop = False
        self.u_ctrl = 0.0
        self.u_applied = 0.0
        self.v_ref = 0.0
        self._t_ctrl: float | None = None
        self._t_low: float | None = None
        self.events: collections.deque[dict[str, Any]] = collections.deque(maxlen=MAX_EVENTS)
        plan = plan_of(config)
        self.maneuvers = (
            ManeuverNode(plan, index, bus, self.pid, self.events.append) if plan else None
        )
        self.phase = self.maneuvers.agent.phase if self.maneuvers is not None else ""
        for j in self.nbrs:
            bus.subscribe(keys.vehicle(self.pid, int(j), "state"), self._inbox.append)
        bus.subscribe(keys.gcs_command(self.pid), self._inbox.append)
        bus.subscribe(keys.gcs_heartbeat(self.pid), lambda rec: self.lifeline.gcs_alive(rec.rx_ns))

    def log(self, text: str) -> None:
        """One line on stderr, never a secret."""
        print(redact_text(f"vehicle {self.i}: {text}"), file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ inbox
    def drain(self) -> None:
        """Handle what arrived since the previous tick (called before every tick)."""
        while self._inbox:
            rec = self._inbox.popleft()
            if rec.topic == "state":
                self._beacon(rec)
            elif rec.topic == "command":
                self._command(rec.msg)
        t = self.clock.now()
        for j, link in self.netem.items():
            for b in link.release(t):
                if j not in self.newest or b.t >= self.newest[j].t:
                    self.newest[j] = b

    def _beacon(self, rec: Received) -> None:
        m = rec.msg
        j = int(m.vehicle)
        if j not in self.monitors or rec.vehicle != j:
            return
        state = State(float(m.t), float(m.p), float(m.v), float(m.a), float(m.u), float(m.gap))
        if not self.checks[j](state, self.clock.at(rec.rx_ns)):
            return
        self.monitors[j].arrived(int(m.seq), (rec.rx_ns - int(m.stamp_ns)) * 1e-9)
        beacon = Beacon(state.t, state.p, state.v, state.a, state.u)
        if not self.clock.running():
            # Before platform time 0 nothing moves: no emulated channel, newest state wins.
            self.newest[j] = beacon
        elif not self.netem[j].offer(beacon.t, beacon, beacon.p - self.estimate.p):
            self.monitors[j].dropped()

    def _command(self, m: Any) -> None:
        if int(m.target) not in (-1, self.i):
            return
        cmd = int(m.command)
        if cmd == CMD["SET_GAINS"]:
            self._queue_gains(str(m.gains_json), int(m.target))
        self.events.append({"command": cmd, "rx_t": self.clock.now(), "stamp_ns": m.stamp_ns})
        if cmd == CMD["START"] and not self.clock.started:
            self.clock.start(int(m.t0_ns))
        elif cmd == CMD["STOP"]:
            self.stopping = True
        elif cmd == CMD["ESTOP"]:
            self.estop = True
        elif cmd == CMD["RECORD_START"]:
            self.recorder.start()
        elif cmd == CMD["RECORD_STOP"]:
            self.recorder.stop()

    # ------------------------------------------------------------------ run-time gains
    def _queue_gains(self, text: str, target: int) -> None:
        if target != -1 and not 0 <= target < self.n:
            return
        targets = list(range(self.n)) if target == -1 else [target]
        try:
            self._gain_jobs.put_nowait((text, targets))
        except queue.Full:
            self._gain_results.append(("refused", "too many gain changes pending", targets))

    def _check_gains(self) -> None:
        # The worker: the exact analysis takes about 0.1 s, the loops never wait for it.
        while (job := self._gain_jobs.get()) is not None:
            text, targets = job
            try:
                verdict = self.platoon_gains.check(parse_update(text), targets)
            except GainsRefusedError as exc:
                self._gain_results.append(("refused", str(exc), targets))
                continue
            self.platoon_gains.apply(verdict)
            self._gain_results.append(("accepted", verdict, targets))

    def _gain_outcomes(self) -> None:
        t = self.clock.now()
        while self._gain_results:
            _, detail, _ = self._gain_results.popleft()
            if isinstance(detail, Verdict):
                gains = detail.gains[self.i]
                self.ctrl.set_gains(gains)
                self.gains_accepted += 1
                self.events.append({"gains": gains.model_dump(), "note": detail.note, "t": t})
                self.log(f"SET_GAINS applied {gains.model_dump()} ({detail.note})")
            else:
                self.gains_refused += 1
                self.alarm = (ALARM["GAINS_REFUSED"], f"SET_GAINS refused: {detail}")
                self.events.append({"gains_refused": detail, "t": t})
                self.log(f"SET_GAINS refused: {detail}")

    def close(self) -> None:
        """End the worker thread."""
        self._gain_jobs.put(None)
        self._gain_worker.join(timeout=5.0)

    # ------------------------------------------------------------------ lowlevel
    def tick_lowlevel(self, now_ns: int) -> None:
        """Plant, sensors, fusion and the 50 Hz low-level loop."""
        t = self.clock.at(now_ns)
        dt = t - self._t_low if self._t_low is not None else 0.0
        self._t_low = t
        self.adapter.step(t)
        r = self.adapter.read(t)
        self.raw_gap = r.gap  # the gap check's source A (before fusion)
        est = self.fusion.step(t, r.odom_p + self.p0, r.odom_v, r.imu_a, r.gap)
        if not all(math.isfinite(x) for x in (est.p, est.v, est.a)):
            self._fail(t, f"non-finite estimate p={est.p} v={est.v} a={est.a}")
            est = self.estimate  # the last finite one
        self.estimate = est
        self.history.append(est)
        if not math.isfinite(self.u_ctrl):
            self._fail(t, f"non-finite command u={self.u_ctrl}")
        target = self._target(est.v)
        # The one low-level stage of the simulator: jerk, then acceleration limits; a
        # non-finite target brakes within them. An e-stop is not jerk-limited.
        du_max = self.jerk * dt if self.jerk is not None and not self.estop else math.inf
        u = limit_command(target, self.u_applied, self.acc_lo, self.acc_hi, du_max)
        if not math.isfinite(u):  # unreachable with finite limits; never pass it on
            u = self.acc_lo
        self.u_applied = u
        if not self.clock.running():
            self.v_ref = est.v if math.isfinite(est.v) else 0.0
        else:
            v_ref = self.v_ref + u * dt
            self.v_ref = max(0.0, v_ref) if math.isfinite(v_ref) else 0.0
        self.adapter.command(t, u, self.v_ref)

    def _fail(self, t: float, why: str) -> None:
        if self.fault is None:
            self.fault = why
            self.alarm = (ALARM["FAULT"], f"fault: {why}; braking to a stop")
            self.events.append({"fault": why, "t": t})
            self.log(f"FAULT: {why}; braking to a stop (latched)")

    def _target(self, v: float) -> float:
        if self.estop:
            return -self.config.runtime.estop_decel if v > STOPPED_SPEED else 0.0
        if self.fault is not None or self.mode == VehicleMode.STOP or self.stopping:
            return -self.config.runtime.brake_decel if v > STOPPED_SPEED else 0.0
        if not self.clock.running():
            return 0.0
        return self.u_ctrl

    # ------------------------------------------------------------------ controller
    def _own_delayed(self, t: float) -> Estimate:
        if not self.config.controller.delay_own_state or self.config.delay <= 0:
            return self.estimate
        target = t - self.config.delay
        chosen = self.history[0] if self.history else self.estimate
        for est in reversed(self.history):
            if est.t <= target + 1e-9:
                chosen = est
                break
        return chosen

    def tick_controller(self, now_ns: int) -> None:
        """The high-level controller (or the leader's profile); sends the command."""
        t = self.clock.at(now_ns)
        period = t - self._t_ctrl if self._t_ctrl is not None else 0.0
        self._t_ctrl = t
        self._gain_outcomes()
        est = self.estimate
        steering = self._maneuver_tick(t, est) if self.clock.running() else None
        decision = self.ctrl.decide(
            t,
            est,
            self._own_delayed(t),
            self.u_ctrl,
            self.newest,
            running=self.clock.running(),
            stopping=self.stopping or self.fault is not None,
            estop=self.estop,
            dt=period,
            raw_gap=self.raw_gap,
            steering=steering,
        )
        mode = decision.mode
        if self.fault is not None and not self.estop:
            mode = VehicleMode.FAULT
        self.u_ctrl = decision.u
        self._safety_alarm(t, decision.u, decision.departure)
        self._gap_check_alarm(t, decision.condemned)
        if not math.isfinite(self.u_ctrl):  # the law failed: the low-level stage brakes
            self._fail(t, f"the controller returned u={self.u_ctrl}")
        if mode != self.mode:
            self.events.append({"mode": mode.label, "t": t})
        self.mode = mode
        gap = est.gap
        desired = self.veh.headway * est.v + self.veh.standstill
        self.bus.send(
            keys.vehicle(self.pid, self.i, "cmd"),
            "ControlCommand",
            vehicle=self.i,
            t=t,
            u=self.u_ctrl,
            u_applied=self.u_applied,
            v_ref=self.v_ref,
            p_est=est.p,
            v_est=est.v,
            a_est=est.a,
            gap=gap,
            spacing_error=gap - desired if math.isfinite(gap) else math.nan,
            mode=mode,
            period=period,
        )
        if self.lifeline.gone(now_ns) is not None and not self.stopping:
            self.stopping = True
            self.events.append({"alone": self.lifeline.reason, "t": t})
            self.log(f"{self.lifeline.reason}: braking to a stop, then exiting")

    def _maneuver_tick(self, t: float, est: Estimate) -> Steering | None:
        """The agent's tick (messages in and out); its lane to the adapter; the steering."""
        node = self.maneuvers
        if node is None:
            return None
        held = {j: (b.t, b.p, b.v) for j, b in self.newest.items()}
        node.tick(observation(t, est.p, est.v, self.raw_gap, held))
        agent = node.agent
        if agent.lane != self.lane:
            self.lane = agent.lane
            set_lane = getattr(self.adapter, "set_lane", None)
            if callable(set_lane):
                set_lane(self.lane)
            self.events.append({"lane": self.lane, "t": t})
        if agent.phase != self.phase:
            self.phase = agent.phase
            self.events.append({"phase": self.phase, "t": t})
            self.log(f"maneuver phase {self.phase} at t = {t:.2f} s")
        return Steering(
            agent.weights,
            agent.extra,
            agent.listens,
            agent.override,
            agent.trust_pred_accel,
            agent.ahead,
        )

    # ------------------------------------------------------------------ v2v, liveness
    def tick_beacon(self, now_ns: int) -> None:
        """The V2V beacon: the fused state with a sequence number and a send stamp."""
        est = self.estimate
        self.bus.send(
            keys.vehicle(self.pid, self.i, "state"),
            "VehicleState",
            vehicle=self.i,
            t=self.clock.at(now_ns),
            p=est.p,
            v=est.v,
            a=est.a,
            u=self.u_applied,
            gap=est.gap,
            mode=self.mode,
            lane=self.lane,
        )

    def tick_links(self, now_ns: int) -> None:
        """Per-link statistics and the dropped-message counters."""
        t = self.clock.at(now_ns)
        links = []
        for j, mon in self.monitors.items():
            newest = self.newest.get(j)
            age = t - newest.t if newest is not None else math.inf
            links.append(
                msgs.make(
                    "Link",
                    sender=j,
                    received=max(0, mon.received),
                    lost=mon.lost,
                    loss=mon.loss,
                    delay_last=mon.delay_last,
                    delay_mean=mon.delay_mean,
                    delay_max=mon.delay_max,
                    age=age,
                    stale=age > self.timeout,
                )
            )
        dropped = self.bus.dropped()
        dropped["malformed"] += sum(c.refused for c in self.checks.values())
        self.bus.send(
            keys.vehicle(self.pid, self.i, "links"),
            "LinkStats",
            vehicle=self.i,
            t=t,
            links=links,
            **dropped,
        )
        self.send_status(now_ns, sum(dropped.values()))

    def sender_stats(self) -> dict[str, dict[str, int]]:
        """Per sender: accepted, forged, replayed, malformed, oversize, invalid."""
        out = {}
        for sender, row in sorted(self.bus.sender_counts().items()):
            j = keys.principal_index(sender)
            check = self.checks.get(j) if j is not None else None
            invalid = check.refused if check is not None else 0
            out[sender] = {
                "accepted": row["ok"] - invalid,
                "forged": row["forged"],
                "replayed": row["replayed"],
                "malformed": row["malformed"],
                "oversize": row["oversize"],
                "invalid": invalid,
            }
        return out

    def missed(self) -> dict[str, tuple[int, int]]:
        """``{loop: (ticks, missed deadlines)}`` of the controller and low-level loops."""
        return {
            name: (task.ticks, task.missed)
            for name, task in self.tasks.items()
            if name in ("controller", "lowlevel")
        }

    def _gap_check_alarm(self, t: float, condemned: tuple[str, ...]) -> None:
        """An event and a log line for each source the gap check condemns (and its safe
        stop), and the alarm from then on (latched, as the condemnation is)."""
        for what in condemned[len(self.condemned) :]:
            self.events.append({"gap_check": what, "t": t})
            self.log(f"GAP CHECK: {what} at t = {t:.2f} s")
        self.condemned = condemned
        if condemned and self.alarm[0] == ALARM["NONE"]:
            self.alarm = (ALARM["GAP_CHECK"], f"gap check: {', '.join(condemned)} condemned")

    def _safety_alarm(self, t: float, u: float, departure: float) -> None:
        """An event when the safety supervisor starts or stops overriding the law, and the
        alarm for the status period while it does (a more severe alarm stays)."""
        acting = departure != 0.0
        if acting != self._safety_acting:
            self.events.append({"safety": "on" if acting else "off", "t": t})
            self._safety_acting = acting
        if acting and self.alarm[0] == ALARM["NONE"]:
            self.alarm = (
                ALARM["SAFETY"],
                f"safety supervisor: u {u + departure:.3f} -> {u:.3f} m/s2 at t = {t:.2f} s",
            )

    def send_status(self, now_ns: int, dropped: int) -> None:
        """The status: the alarm now, missed deadlines, gain changes, per-sender counts."""
        missed = self.missed()
        alarm, text = self.alarm
        lost = sum(m for _, m in missed.values())
        if self.fault is not None:
            alarm, text = ALARM["FAULT"], f"fault: {self.fault}; braking to a stop"
        elif alarm == ALARM["NONE"] and lost > self._missed_before:
            alarm = ALARM["DEADLINE"]
            text = f"{lost - self._missed_before} deadlines missed in the last second"
        elif alarm == ALARM["NONE"] and dropped > self._dropped_before:
            alarm = ALARM["INVALID"]
            text = f"{dropped - self._dropped_before} received messages dropped in the last second"
        self._missed_before, self._dropped_before = lost, dropped
        if self.fault is None:
            self.alarm = (ALARM["NONE"], "")  # a refused gain change alarms for one period
        senders = [msgs.make("SenderStats", sender=s, **c) for s, c in self.sender_stats().items()]
        ctrl, low = missed.get("controller", (0, 0)), missed.get("lowlevel", (0, 0))
        self.bus.send(
            keys.vehicle(self.pid, self.i, "status"),
            "VehicleStatus",
            vehicle=self.i,
            t=self.clock.at(now_ns),
            mode=self.mode,
            alarm=alarm,
            alarm_text=text,
            controller_ticks=ctrl[0],
            controller_missed=ctrl[1],
            lowlevel_ticks=low[0],
            lowlevel_missed=low[1],
            gains_accepted=self.gains_accepted,
            gains_refused=self.gains_refused,
            senders=senders,
            lane=self.lane,
            phase=self.phase,
        )

    def tick_heartbeat(self, now_ns: int) -> None:
        """Liveness out; the recorder's health and the lifeline in."""
        if self.recorder.error is not None:
            self.failure = self.recorder.error
            self._stop.set()
        if self.lifeline.gone(now_ns) is not None and (
            (self.stopping and self.estimate.v <= STOPPED_SPEED) or self.lifeline.overdue()
        ):
            self._stop.set()
        self.bus.send(
            keys.vehicle(self.pid, self.i, "heartbeat"),
            "Heartbeat",
            vehicle=self.i,
            t=self.clock.at(now_ns),
            mode=self.mode,
            started=self.clock.started,
            recording=self.recorder.recording,
        )

    # ------------------------------------------------------------------ run
    def run(self, stop: StopRequest) -> dict[str, LoopStats]:
        """Run every node until ``stop`` is set; return the loops' measured periods."""
        scale = self.config.runtime.time_scale
        self._stop = stop
        sched = Scheduler(idle=self.drain, measure=self.clock.running)
        rates = {
            "lowlevel": self.config.lowlevel.rate,
            "controller": control_rate(self.config),
            "v2v": beacon_rate(self.config),
        }
        sched.add("lowlevel", 1.0 / rates["lowlevel"] / scale, self.tick_lowlevel)
        sched.add("controller", 1.0 / rates["controller"] / scale, self.tick_controller)
        sched.add("v2v", 1.0 / rates["v2v"] / scale, self.tick_beacon)
        sched.add("links", LINKS_PERIOD / scale, self.tick_links)
        sched.add("heartbeat", self.config.runtime.heartbeat_period, self.tick_heartbeat)
        self.tasks = {task.name: task for task in sched.tasks}
        sched.run(stop)
        self.send_status(time.time_ns(), sum(self.bus.dropped().values()))  # the final one
        # Platform-time periods (wall periods times the scale).
        return {
            name: loop_stats(
                name, 1.0 / rates[name], [x * scale for x in task.periods], task.missed
            )
            for task in sched.tasks
            if (name := task.name) in rates
        }


def _setter(stop: StopRequest) -> Any:
    def handler(*_: object) -> None:
        stop.set()  # a threading.Event the caller gave

    return handler


def main(
    config_path: str | Path,
    vehicle_index: int,
    *,
    listen: Sequence[str],
    connect: Sequence[str],
    bag: str | Path | None = None,
    record: bool = False,
    stop: StopRequest | None = None,
) -> int:
    """Run vehicle ``vehicle_index`` until SIGINT/SIGTERM (or ``stop``); 0 on a clean exit.

    With ``bag`` the recording goes to ``bag/vehicle<i>/`` (started at once with ``record``,
    or by the GCS), with a ``summary.json`` of loop periods, links and events at the end.
    """
    config = load_config(config_path)
    rt = config.runtime
    # Zenoh delivers in its own threads; a short GIL switch interval lets a callback in
    # (and stamp its receive time) while a node is computing, instead of after 5 ms.
    sys.setswitchinterval(SWITCH_INTERVAL)
    if not 0 <= vehicle_index < config.n:
        raise ConfigError(f"vehicle index: must be in 0..{config.n - 1}, got {vehicle_index}")
    keyring = resolve_keyring(
        rt.key, rt.key_env, keys.principal(vehicle_index), config.n, traffic=traffic_count(config)
    )
    root = Path(bag) / f"vehicle{vehicle_index}" if bag is not None else None
    recorder = Recorder(root, rt.bag_segment)
    holder: list[Vehicle] = []
    if threading.current_thread() is threading.main_thread():
        # A handler that only appends (SignalStop): SIGINT from the terminal and SIGTERM
        # from the launcher arriving together cannot deadlock the scheduler's wait.
        signals = SignalStop()
        stop = stop or signals
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signals.handler if stop is signals else _setter(stop))

        def orphaned(*_: object) -> None:  # the parent-death signal: stop safely, then exit
            if holder:
                holder[0].lifeline.lost("launcher died (SIGHUP)")

        signal.signal(signal.SIGHUP, orphaned)
    stop = stop or threading.Event()
    bus = Bus(listen, connect, keyring, multicast=rt.multicast_scouting, record=recorder.write)
    with bus:
        vehicle = Vehicle(config, vehicle_index, bus, recorder)
        holder.append(vehicle)
        if record:
            recorder.start()
        try:
            stats = vehicle.run(stop)
        finally:
            vehicle.close()
            vehicle.adapter.close()
        dropped = bus.dropped()
    recorder.stop()
    summary = {
        "vehicle": vehicle_index,
        "loops": {k: s.to_dict() for k, s in stats.items()},
        "missed_deadlines": {k: s.missed for k, s in stats.items()},
        "dropped": dropped,
        "senders": vehicle.sender_stats(),
        "gains": {"accepted": vehicle.gains_accepted, "refused": vehicle.gains_refused},
        "fault": vehicle.fault,
        "alone": vehicle.lifeline.reason,
        "links": {
            str(j): {
                "received": m.received,
                "lost": m.lost,
                "delay_mean": m.delay_mean,
                "delay_max": m.delay_max,
            }
            for j, m in vehicle.monitors.items()
        },
        "maneuvers": (
            {"phase": vehicle.phase, "lane": vehicle.lane, "dropped": vehicle.maneuvers.dropped}
            if vehicle.maneuvers is not None
            else None
        ),
        "events": list(vehicle.events),
        "written": recorder.count,
    }
    if root is not None and root.is_dir() and recorder.error is None:  # something recorded
        try:
            (root / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
        except OSError as exc:
            vehicle.failure = f"recorder: cannot write {root / 'summary.json'} ({exc})"
    for s in stats.values():
        print(f"vehicle {vehicle_index} {s}", flush=True)
    if vehicle.failure is not None:
        raise RunError(vehicle.failure)
    if vehicle.lifeline.reason is not None:
        print(f"vehicle {vehicle_index}: {vehicle.lifeline.reason}; stopped", file=sys.stderr)
        return 1
    return 0


def _cli(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m platoonlab.runtime.vehicle")
    parser.add_argument("config")
    parser.add_argument("index", type=int)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    parser.add_argument("--bag", default=None)
    parser.add_argument("--record", action="store_true")
    args = parser.parse_args(argv)
    try:
        return main(
            args.config,
            args.index,
            listen=args.listen,
            connect=args.connect,
            bag=args.bag,
            record=args.record,
        )
    except PlatoonlabError as exc:
        # Launched, a failed recorder is reported once, by the launcher.
        if not (isinstance(exc, RunError) and os.environ.get(LAUNCHER_ENV)):
            print(redact_text(f"platoonlab vehicle {args.index}: {exc}"), file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    code = _cli()
    # Everything is closed and written by now. Skip the interpreter's finalisation: with
    # Zenoh's runtime threads still around it can stall for seconds on a loaded machine.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
