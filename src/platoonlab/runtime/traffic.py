"""A traffic process: the non-platoon vehicle of one cut-in of ``[[maneuvers]]``.

Traffic vehicle ``k`` is the ``k``-th cut-in (:class:`platoonlab.maneuver.plan.Intruder`,
``plan.traffic[k]``); ``platoonlab launch`` starts one process per cut-in, as principal
``traffic/<k>`` (its own keyring: it can sign only its own topics). It never communicates
with the platoon: it publishes its ground truth (``traffic/<k>/truth``, a ``VehicleState``
with its lane, at ``[runtime] truth_rate``), which the simulated vehicles' radars see
(:func:`platoonlab.runtime.adapter.range_ahead`), and a heartbeat (``traffic/<k>/heartbeat``)
the launcher waits for before START.

The script (the maneuver design's, as the native engine's :mod:`platoonlab.maneuver.
traffic`): absent before ``start``; at ``start`` it appears in lane 1 beside the gap in
front of the follower F (its centre in the middle of F's gap, front at ``p_F + g_F / 2 + L
/ 2``, at F's speed, from F's newest truth); it is in lane 0 at ``start + lane_change``,
commands ``accel`` for ``brake`` s, then 0 (the lag settles at a constant speed; it never
reverses); with ``stay`` it is back in lane 1 at ``start + lane_change + stay +
lane_change`` (:attr:`~platoonlab.maneuver.plan.Intruder.exit`) and drives on there.

It stops on SIGINT/SIGTERM (exit 0), and on its own when the launcher or the GCS is gone
(:mod:`~.lifeline`; exit 1). Entry point: ``python -m platoonlab.runtime.traffic CONFIG K
--listen EP --connect EP ...`` (what ``platoonlab launch`` runs), or :func:`main`.
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import sys
import threading
import time
from collections.abc import Sequence
from pathlib import Path

from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.interrupt import SignalStop, StopRequest
from platoonlab.io import msgs
from platoonlab.maneuver import traffic as script
from platoonlab.maneuver.plan import Intruder
from platoonlab.model.lag import lag_step, zoh_scalar
from platoonlab.modes import VehicleMode
from platoonlab.redact import redact_text
from platoonlab.runtime import keys
from platoonlab.runtime.auth import resolve_keyring
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock
from platoonlab.runtime.lifeline import Lifeline
from platoonlab.runtime.validate import Bounds, State, StateCheck
from platoonlab.runtime.world import plan_of, traffic_count


class Intruding:
    """The motion of one intruder (pure: the caller passes times in). Its plant is its
    follower's lag ``tau a' + a = u`` (eq. ``vehicel_model``), stepped exactly (ZOH) with
    the command held between the script's switches, as the native engine's intruder."""

    def __init__(self, intruder: Intruder, tau: float) -> None:
        self.x = intruder
        self.tau = tau
        self.placed = False
        self.t = self.p = self.v = self.a = 0.0

    def place(self, t: float, p_f: float, v_f: float, gap_f: float) -> None:
        """Appear at ``t`` [s] beside the gap in front of F: F at ``p_f`` [m] with speed
        ``v_f`` [m/s] and gap ``gap_f`` [m]; its centre in the middle of that gap."""
        p, v = script.spawn(self.x, p_f, v_f, gap_f)
        self.t, self.p, self.v, self.a = t, p, max(v, 0.0), 0.0
        self.placed = True

    def command(self, t: float) -> float:
        """The scripted acceleration at ``t`` [m/s^2]: ``accel`` for ``brake`` s after it
        enters lane 0, else 0."""
        return float(script.command(self.x, t))

    def lane(self, t: float) -> int:
        """1 until it is in lane 0 (``enter``), 0 until it is back in lane 1 (``exit``) (1
        before its start too: it is never published before it appears)."""
        lane = int(script.lane(self.x, t))
        return 1 if lane == script.ABSENT else lane

    def advance(self, t: float) -> None:
        """Move on to ``t`` [s]: exact ZOH steps between the command's switches; it never
        reverses (at rest with a braking command it stays at rest)."""
        x = self.x
        cuts = sorted({c for c in (x.enter, x.enter + x.brake) if self.t < c < t} | {t})
        for c in cuts:
            dt = c - self.t
            if dt <= 0.0:
                continue
            u = self.command(self.t)
            self.p, self.v, self.a = lag_step(self.p, self.v, self.a, u, *zoh_scalar(self.tau, dt))
            if self.v < 0.0:
                self.v, self.a = 0.0, max(self.a, 0.0)
            self.t = c


class Traffic:
    """Traffic vehicle ``k`` of ``config`` on ``bus`` (see the module docstring)."""

    def __init__(self, config: Config, k: int, bus: Bus) -> None:
        plan = plan_of(config)
        if plan is None or not 0 <= k < len(plan.traffic):
            raise ConfigError(f"traffic index: must be in 0..{traffic_count(config) - 1}, got {k}")
        self.config = config
        self.k = k
        self.bus = bus
        self.intruder = plan.traffic[k]
        tau = config.vehicles[self.intruder.follower].tau
        self.motion = Intruding(self.intruder, tau)
        scratch = Intruding(self.intruder, tau)  # load the compiled plant step now, before
        scratch.place(0.0, 0.0, 1.0, 1.0)  # START: its first call takes seconds on a
        scratch.advance(0.01)  # loaded machine, and the intruder would stall in the gap
        rt = config.runtime
        self.pid = rt.platoon_id
        self.clock = PlatformClock(scale=rt.time_scale)
        self.lifeline = Lifeline.from_env(rt.gcs_timeout)
        f = self.intruder.follower
        self._check = StateCheck(Bounds.of(config, f))
        self._follower: State | None = None
        self._lock = threading.Lock()
        self.key = keys.traffic(self.pid, k, "truth")
        self.published = 0
        bus.subscribe(keys.vehicle(self.pid, f, "truth"), self._truth)
        bus.subscribe(keys.gcs_command(self.pid), self._command)
        bus.subscribe(keys.gcs_heartbeat(self.pid), lambda rec: self.lifeline.gcs_alive(rec.rx_ns))

    def log(self, text: str) -> None:
        """One line on stderr."""
        print(redact_text(f"traffic {self.k}: {text}"), file=sys.stderr, flush=True)

    def _truth(self, rec: Received) -> None:
        m = rec.msg
        if rec.vehicle != self.intruder.follower or int(m.vehicle) != rec.vehicle:
            return
        state = State(float(m.t), float(m.p), float(m.v), float(m.a), float(m.u), float(m.gap))
        with self._lock:
            if self._check(state, self.clock.at(rec.rx_ns)):
                self._follower = state

    def _command(self, rec: Received) -> None:
        m = rec.msg
        start = msgs.constant("GcsCommand", "START")
        if int(m.command) == start and int(m.target) == -1 and not self.clock.started:
            self.clock.start(int(m.t0_ns))

    def tick(self, now_ns: int) -> None:
        """Place the intruder at its start, move it, publish its truth."""
        t = self.clock.at(now_ns)
        mo = self.motion
        if not self.clock.running() or t < self.intruder.start:
            return
        if not mo.placed:
            with self._lock:
                f = self._follower
            if f is None or not math.isfinite(f.gap):
                return  # no truth of F (or its gap) yet: appear at the next tick
            dt = max(0.0, t - f.t)
            mo.place(t, f.p + f.v * dt, f.v, f.gap)
            self.log(
                f"beside the gap in front of vehicle {self.intruder.follower} at t = {t:.2f} s"
            )
        mo.advance(t)
        self.bus.send(
            self.key,
            "VehicleState",
            vehicle=self.k,
            t=t,
            p=mo.p,
            v=mo.v,
            a=mo.a,
            u=mo.command(t),
            gap=math.nan,
            mode=VehicleMode.IDLE,
            lane=mo.lane(t),
        )
        self.published += 1

    def heartbeat(self, now_ns: int) -> None:
        """Liveness out (the launcher waits for it before START)."""
        self.bus.send(
            keys.traffic(self.pid, self.k, "heartbeat"),
            "Heartbeat",
            vehicle=self.k,
            t=self.clock.at(now_ns),
            mode=VehicleMode.IDLE,
            started=self.clock.started,
            recording=False,
        )

    def run(self, stop: StopRequest) -> None:
        """Tick at ``truth_rate`` and beat at ``heartbeat_period`` until ``stop`` or the
        launcher or GCS is gone."""
        rt = self.config.runtime
        period = 1.0 / rt.truth_rate / rt.time_scale
        next_tick = next_beat = time.monotonic()
        while not stop.is_set():
            now = time.monotonic()
            if now >= next_beat:
                self.heartbeat(time.time_ns())
                next_beat = now + rt.heartbeat_period
                if self.lifeline.gone(time.time_ns()) is not None:
                    self.log(f"{self.lifeline.reason}; exiting")
                    return
            if now >= next_tick:
                self.tick(time.time_ns())
                next_tick = max(next_tick + period, now)
            stop.wait(max(0.0, min(next_tick, next_beat) - time.monotonic()))


def main(
    config_path: str | Path,
    k: int,
    *,
    listen: Sequence[str],
    connect: Sequence[str],
    stop: StopRequest | None = None,
) -> int:
    """Run traffic vehicle ``k`` until SIGINT/SIGTERM (or ``stop``); 0 on a clean exit, 1
    when it stopped because the launcher or the GCS was gone."""
    config = load_config(config_path)
    rt = config.runtime
    count = traffic_count(config)
    if count == 0:
        raise ConfigError("traffic index: the config has no cut-in, so no traffic to run")
    if not 0 <= k < count:
        raise ConfigError(f"traffic index: must be in 0..{count - 1}, got {k}")
    stop = stop or (SignalStop() if threading.current_thread() is threading.main_thread() else None)
    if isinstance(stop, SignalStop):
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, stop.handler)
    stop = stop or threading.Event()
    keyring = resolve_keyring(
        rt.key, rt.key_env, keys.traffic_principal(k), config.n, traffic=count
    )
    with Bus(listen, connect, keyring, multicast=rt.multicast_scouting) as bus:
        traffic = Traffic(config, k, bus)
        traffic.run(stop)
    print(f"traffic {k}: {traffic.published} truth messages", flush=True)
    return 1 if traffic.lifeline.reason is not None else 0


def _cli(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m platoonlab.runtime.traffic")
    parser.add_argument("config")
    parser.add_argument("index", type=int)
    parser.add_argument("--listen", action="append", default=[])
    parser.add_argument("--connect", action="append", default=[])
    args = parser.parse_args(argv)
    try:
        return main(args.config, args.index, listen=args.listen, connect=args.connect)
    except PlatoonlabError as exc:
        print(redact_text(f"platoonlab traffic {args.index}: {exc}"), file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    code = _cli()
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)  # as a vehicle: skip the finalisation Zenoh's threads can stall
