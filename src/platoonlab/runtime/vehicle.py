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
    (:class:`~.controller.ControllerNode`, pure).
``v2v`` (``comms.rate``, the controller rate when unset)
    sends the beacon; arriving beacons pass the link's emulated loss and delay
    (:mod:`~.netem`) and are measured per link; ``links`` sends the statistics at 1 Hz.
``heartbeat`` (``runtime.heartbeat_period``); the *recorder* is a thread (:mod:`~.recorder`).

Modes and faults: a follower whose neighbour data is older than ``comms.timeout`` (or
missing) falls back to the ``[fallback]`` controller (ACC) on its range sensor; with the
range sensor lost too it brakes to a stop (``runtime.brake_decel``). GCS STOP brakes to a
stop, ESTOP brakes with ``runtime.estop_decel`` from the next low-level tick (well within one
control period) and is latched (a new START does not clear it; relaunch).

Entry point: ``python -m platoonlab.runtime.vehicle CONFIG INDEX --listen EP --connect EP
... [--bag DIR] [--record]`` (what ``platoonlab launch`` runs), or :func:`main`.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ValidationError

from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.adapter import HardwareAdapter, open_adapter
from platoonlab.runtime.auth import resolve_key
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock
from platoonlab.runtime.controller import (
    MODE,
    MODE_NAME,
    STOPPED_SPEED,
    Beacon,
    ControllerNode,
    beacon_rate,
    control_rate,
)
from platoonlab.runtime.fusion import Estimate, Fusion
from platoonlab.runtime.netem import LinkModel, LinkMonitor, Netem
from platoonlab.runtime.recorder import Recorder
from platoonlab.runtime.scheduler import LoopStats, Scheduler, loop_stats
from platoonlab.sim.plan import initial_state

CMD = {
    name: msgs.constant("GcsCommand", name)
    for name in ("START", "STOP", "ESTOP", "RECORD_START", "RECORD_STOP", "SET_GAINS")
}
LINKS_PERIOD = 1.0
"""Period of the link statistics [s, platform time]."""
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
        pos, _ = initial_state(config)
        self.p0 = float(pos[index])
        s = config.sensors
        self.fusion = Fusion(s.speed_noise, s.accel_noise, s.gap_noise)
        self.estimate = Estimate(0.0, self.p0, 0.0, 0.0, math.nan, math.nan)
        self.history: collections.deque[Estimate] = collections.deque(maxlen=4096)
        self.ctrl = ControllerNode(config, index)
        self.nbrs = self.ctrl.nbrs
        self.timeout = self.ctrl.timeout
        # V2V.
        rng = np.random.default_rng([config.comms.seed, 104729, index])
        self.netem = {
            int(j): Netem(LinkModel.of(config.comms, int(j), index), rng) for j in self.nbrs
        }
        self.monitors = {int(j): LinkMonitor(int(j)) for j in self.nbrs}
        self.newest: dict[int, Beacon] = {}
        self._inbox: collections.deque[Received] = collections.deque()
        # Mode and commands.
        self.mode = MODE["IDLE"]
        self.stopping = False
        self.estop = False
        self.u_ctrl = 0.0
        self.u_applied = 0.0
        self.v_ref = 0.0
        self._t_ctrl: float | None = None
        self._t_low: float | None = None
        self.events: list[dict[str, Any]] = []
        for j in self.nbrs:
            bus.subscribe(keys.vehicle(self.pid, int(j), "state"), self._inbox.append)
        bus.subscribe(keys.gcs_command(self.pid), self._inbox.append)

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
        self.monitors[j].arrived(int(m.seq), (rec.rx_ns - int(m.stamp_ns)) * 1e-9)
        beacon = Beacon(float(m.t), float(m.p), float(m.v), float(m.a), float(m.u))
        if not self.clock.running():
            # Before platform time 0 nothing moves: no emulated channel, newest state wins.
            self.newest[j] = beacon
        elif not self.netem[j].offer(beacon.t, beacon):
            self.monitors[j].dropped()

    def _command(self, m: Any) -> None:
        if int(m.target) not in (-1, self.i):
            return
        cmd = int(m.command)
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
        elif cmd == CMD["SET_GAINS"]:
            self._set_gains(str(m.gains_json))

    def _set_gains(self, text: str) -> None:
        try:
            update = json.loads(text)
            gains = self.ctrl.cls.Params.model_validate({**self.ctrl.gains.model_dump(), **update})
        except (ValueError, TypeError, ValidationError) as exc:
            print(f"vehicle {self.i}: SET_GAINS rejected: {exc}", file=sys.stderr)
            return
        self.ctrl.set_gains(gains)

    # ------------------------------------------------------------------ lowlevel
    def tick_lowlevel(self, now_ns: int) -> None:
        """Plant, sensors, fusion and the 50 Hz low-level loop."""
        t = self.clock.at(now_ns)
        dt = t - self._t_low if self._t_low is not None else 0.0
        self._t_low = t
        self.adapter.step(t)
        r = self.adapter.read(t)
        est = self.fusion.step(t, r.odom_p + self.p0, r.odom_v, r.imu_a, r.gap)
        self.estimate = est
        self.history.append(est)
        target = self._target(est.v)
        jerk = self.config.lowlevel.jerk_limit
        if jerk is not None and not self.estop and dt > 0:
            step = jerk * dt
            target = min(max(target, self.u_applied - step), self.u_applied + step)
        limits = self.veh.accel_limits
        if limits is not None:
            target = min(max(target, limits[0]), limits[1])
        self.u_applied = target
        if not self.clock.running():
            self.v_ref = est.v
        else:
            self.v_ref = max(0.0, self.v_ref + target * dt)
        self.adapter.command(t, target, self.v_ref)

    def _target(self, v: float) -> float:
        if self.estop:
            return -self.config.runtime.estop_decel if v > STOPPED_SPEED else 0.0
        if self.mode == MODE["STOP"] or self.stopping:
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
        est = self.estimate
        decision = self.ctrl.decide(
            t,
            est,
            self._own_delayed(t),
            self.u_ctrl,
            self.newest,
            running=self.clock.running(),
            stopping=self.stopping,
            estop=self.estop,
            dt=period,
        )
        mode = decision.mode
        self.u_ctrl = decision.u
        if mode != self.mode:
            self.events.append({"mode": MODE_NAME[mode], "t": t})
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
        self.bus.send(
            keys.vehicle(self.pid, self.i, "links"),
            "LinkStats",
            vehicle=self.i,
            t=t,
            links=links,
            **dropped,
        )

    def tick_heartbeat(self, now_ns: int) -> None:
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
    def run(self, stop: threading.Event) -> dict[str, LoopStats]:
        """Run every node until ``stop`` is set; return the loops' measured periods."""
        scale = self.config.runtime.time_scale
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
        sched.run(stop)
        # Platform-time periods (wall periods times the scale).
        return {
            name: loop_stats(name, 1.0 / rates[name], [x * scale for x in task.periods])
            for task in sched.tasks
            if (name := task.name) in rates
        }


def main(
    config_path: str | Path,
    vehicle_index: int,
    *,
    listen: Sequence[str],
    connect: Sequence[str],
    bag: str | Path | None = None,
    record: bool = False,
    stop: threading.Event | None = None,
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
    key = resolve_key(rt.key, rt.key_env)
    root = Path(bag) / f"vehicle{vehicle_index}" if bag is not None else None
    recorder = Recorder(root, rt.bag_segment)
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    with Bus(listen, connect, key, multicast=rt.multicast_scouting, record=recorder.write) as bus:
        vehicle = Vehicle(config, vehicle_index, bus, recorder)
        if record:
            recorder.start()
        stats = vehicle.run(stop)
        vehicle.adapter.close()
        dropped = bus.dropped()
    recorder.stop()
    summary = {
        "vehicle": vehicle_index,
        "loops": {k: s.to_dict() for k, s in stats.items()},
        "dropped": dropped,
        "links": {
            str(j): {
                "received": m.received,
                "lost": m.lost,
                "delay_mean": m.delay_mean,
                "delay_max": m.delay_max,
            }
            for j, m in vehicle.monitors.items()
        },
        "events": vehicle.events,
        "written": recorder.count,
    }
    if root is not None and root.is_dir():  # something was recorded
        (root / "summary.json").write_text(json.dumps(summary, indent=1, default=str) + "\n")
    for s in stats.values():
        print(f"vehicle {vehicle_index} {s}", flush=True)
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
        print(f"platoonlab vehicle {args.index}: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    code = _cli()
    # Everything is closed and written by now. Skip the interpreter's finalisation: with
    # Zenoh's runtime threads still around it can stall for seconds on a loaded machine.
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)
