"""``platoonlab launch``: one OS process per vehicle, the GCS backend in the launcher.

:class:`Platform` picks the Zenoh endpoints (``[runtime]``, else free loopback TCP ports),
the key (``[runtime] key``, the ``key_env`` variable, else a fresh one handed to the
children through that variable, never on the command line), starts the vehicle processes
and one traffic process per cut-in of ``[[maneuvers]]`` (:mod:`~.traffic`, on a free
loopback port, connected to the GCS and every vehicle), waits for their heartbeats, sends
START and, at the end (``duration`` of platform time,
SIGINT/SIGTERM or :meth:`Platform.stop`), sends SIGTERM to every child (a child still
importing dies quietly; one running stops cleanly, as on SIGINT), waits for clean exits and
kills only what does not exit within ``grace`` seconds::

    with Platform(config_path, bag="run1") as platform:
        platform.start()
        platform.wait(duration=20.0)        # platform time
        platform.backend.command("estop")
        result = platform.stop()            # LaunchResult: exit codes, bag

Keys: the launcher keeps the platoon secret; each vehicle process gets only its own keyring
(:class:`~.auth.Keyring`, in :data:`~.auth.KEYRING_ENV`), so it can neither pose as the GCS
nor as another vehicle. The launcher sends a GCS heartbeat (``gcs/heartbeat``) and passes its
pid (:data:`~.lifeline.LAUNCHER_ENV`): a vehicle whose launcher dies (even by SIGKILL) stops
safely and exits on its own within the bound stated in :mod:`~.lifeline`. A recorder that
fails during the run (the launcher's or a vehicle's) ends the run with :class:`LaunchError`.
At the end :func:`launch` prints the missed deadlines of every vehicle.

Several hosts: give ``[runtime] gcs_listen`` and ``vehicle_listen`` reachable endpoints
(``tcp/192.168.1.10:7447``, ...), export the same key in ``key_env`` everywhere, and start
vehicle ``i`` on its host with ``python -m platoonlab.runtime.vehicle CONFIG i --listen
<vehicle_listen[i]> --connect <gcs_listen> --connect <other vehicles>`` (see
:meth:`Platform.vehicle_argv`); :class:`Platform` itself starts every vehicle locally.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.gcs.backend import GcsBackend
from platoonlab.interrupt import SignalStop, StopRequest
from platoonlab.modes import VehicleMode
from platoonlab.runtime import keys
from platoonlab.runtime.auth import KEYRING_ENV, Keyring, new_key, resolve_key
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.lifeline import LAUNCHER_ENV
from platoonlab.runtime.recorder import Recorder
from platoonlab.runtime.vehicle import RECORDER_EXIT
from platoonlab.runtime.world import traffic_count


class LaunchError(PlatoonlabError, RuntimeError):
    """The platform could not be started (a vehicle process did not come up)."""


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@dataclass(frozen=True)
class Endpoints:
    """Zenoh endpoints of the GCS backend and of every vehicle (leader first)."""

    gcs: str
    vehicles: tuple[str, ...]

    @classmethod
    def of(cls, config: Config) -> Endpoints:
        rt = config.runtime
        if rt.vehicle_listen is not None and len(rt.vehicle_listen) != config.n:
            raise ConfigError(
                f"runtime.vehicle_listen: needs {config.n} endpoints, got {len(rt.vehicle_listen)}"
            )
        gcs = rt.gcs_listen or f"tcp/127.0.0.1:{free_port()}"
        vehicles = rt.vehicle_listen or tuple(
            f"tcp/127.0.0.1:{free_port()}" for _ in range(config.n)
        )
        return cls(gcs, tuple(vehicles))


@dataclass(frozen=True)
class LaunchResult:
    """How the run ended: exit status per vehicle process, and where the bag is."""

    returncodes: tuple[int | None, ...]
    killed: tuple[int, ...]
    bag: Path | None
    wall_time: float  # [s]
    missed: tuple[dict[str, tuple[int, int]], ...] = ()  # per vehicle {loop: (ticks, missed)}
    traffic: tuple[int | None, ...] = ()  # exit status per traffic process

    def deadline_summary(self) -> list[str]:
        """One line per vehicle: missed deadlines of its 10 Hz and 50 Hz loops."""
        lines = []
        for i, loops in enumerate(self.missed):
            parts = [
                f"{name} {m}/{n} ({m / n:.1%})" if n else f"{name} no ticks"
                for name, (n, m) in sorted(loops.items())
            ]
            lines.append(
                f"vehicle {i}: missed deadlines " + (", ".join(parts) if parts else "unknown")
            )
        return lines

    @property
    def clean(self) -> bool:
        """Every vehicle (and traffic) process exited by itself with status 0."""
        return not self.killed and all(rc == 0 for rc in (*self.returncodes, *self.traffic))


class Platform:
    """The running platform (see the module docstring)."""

    def __init__(
        self,
        config_path: str | Path,
        *,
        bag: str | Path | None = None,
        grace: float = 10.0,
        startup_timeout: float = 60.0,
    ) -> None:
        self.config_path = Path(config_path)
        self.config = load_config(self.config_path)
        # Without ``bag`` nothing is recorded until the GCS sends RECORD_START; the bag then
        # goes to ./bags/run-<date>-<time>/.
        self.record = bag is not None
        self.bag = (
            Path(bag) if bag is not None else Path("bags") / time.strftime("run-%Y%m%d-%H%M%S")
        )
        self.grace = grace
        self.startup_timeout = startup_timeout
        self.endpoints = Endpoints.of(self.config)
        rt = self.config.runtime
        env = dict(os.environ)
        secret = resolve_key(rt.key, rt.key_env, env) if rt.key or env.get(rt.key_env) else None
        self.secret = secret if secret is not None else new_key().encode()
        # The children get their keyrings, never the platoon secret.
        env.pop(rt.key_env, None)
        env.pop(KEYRING_ENV, None)
        env[LAUNCHER_ENV] = str(os.getpid())
        self.env = env
        n = self.config.n
        self.traffic_count = traffic_count(self.config)
        self.recorder = Recorder(self.bag / "gcs", rt.bag_segment)
        self.bus = Bus(
            [self.endpoints.gcs],
            [*self.endpoints.vehicles, *rt.connect],
            Keyring.of(self.secret, "gcs", n, self.traffic_count),
            multicast=rt.multicast_scouting,
            record=self.recorder.write,
        )
        self.procs: list[subprocess.Popen[bytes]] = []
        self.traffic: list[subprocess.Popen[bytes]] = []
        self._traffic_alive: set[int] = set()
        self.backend: GcsBackend
        self._started = time.monotonic()
        self._beating = threading.Event()
        self._heart: threading.Thread | None = None
        self.missed: list[dict[str, tuple[int, int]]] = [{} for _ in range(n)]

    def keyring(self, principal: str) -> Keyring:
        """The keyring of ``principal`` (``"gcs"``, ``"vehicle/<i>"``) in this launch."""
        return Keyring.of(self.secret, principal, self.config.n, self.traffic_count)

    def vehicle_env(self, i: int) -> dict[str, str]:
        """The environment of vehicle ``i``'s process: its keyring, the launcher's pid."""
        return {**self.env, KEYRING_ENV: self.keyring(keys.principal(i)).to_env()}

    def _status(self, rec: Received) -> None:
        i = rec.vehicle
        if i is not None and 0 <= i < self.config.n:
            m = rec.msg
            self.missed[i] = {
                "controller": (int(m.controller_ticks), int(m.controller_missed)),
                "lowlevel": (int(m.lowlevel_ticks), int(m.lowlevel_missed)),
            }

    def _heartbeat(self) -> None:
        # The GCS heartbeat: the vehicles' lifeline (runtime.lifeline).
        rt = self.config.runtime
        key = keys.gcs_heartbeat(rt.platoon_id)
        while not self._beating.wait(rt.heartbeat_period):
            self.bus.send(
                key,
                "Heartbeat",
                vehicle=0,
                t=0.0,
                mode=VehicleMode.IDLE,  # the launcher is no vehicle
                started=bool(self.procs),
                recording=self.recorder.recording,
            )

    def traffic_argv(self, k: int) -> list[str]:
        """The command line of traffic process ``k`` (cut-in ``k``'s intruder)."""
        ep = self.endpoints
        argv = [sys.executable, "-m", "platoonlab.runtime.traffic", str(self.config_path), str(k)]
        argv += ["--listen", f"tcp/127.0.0.1:{free_port()}"]
        for e in [ep.gcs, *ep.vehicles, *self.config.runtime.connect]:
            argv += ["--connect", e]
        return argv

    @staticmethod
    def _recorded(_rec: Received) -> None:
        """A subscription that only records (the bus writes what it receives)."""

    def _traffic_beat(self, rec: Received) -> None:
        k = keys.traffic_index(rec.key)
        if k is not None and 0 <= k < self.traffic_count:
            self._traffic_alive.add(k)

    def vehicle_argv(self, i: int) -> list[str]:
        """The command line of vehicle ``i``'s process."""
        ep = self.endpoints
        others = [e for k, e in enumerate(ep.vehicles) if k != i]
        argv = [sys.executable, "-m", "platoonlab.runtime.vehicle", str(self.config_path), str(i)]
        argv += ["--listen", ep.vehicles[i]]
        for e in [ep.gcs, *others, *self.config.runtime.connect]:
            argv += ["--connect", e]
        argv += ["--bag", str(self.bag)]
        if self.record:
            argv.append("--record")
        return argv

    def __enter__(self) -> Platform:
        if self.bag.exists() and any(self.bag.iterdir()):
            raise ConfigError(f"--bag: {self.bag} exists and is not empty")
        self.bus.__enter__()
        self.backend = GcsBackend(self.config, self.bus, recorder=self.recorder)
        pid = self.config.runtime.platoon_id
        self.bus.subscribe(keys.vehicles(pid, "status"), self._status)
        if self.config.maneuvers:  # recorded in the GCS's bag as they arrive
            self.bus.subscribe(keys.vehicles(pid, keys.MANEUVER), self._recorded)
        if self.traffic_count:
            self.bus.subscribe(keys.traffics(pid, "heartbeat"), self._traffic_beat)
            self.bus.subscribe(keys.traffics(pid, "truth"), self._recorded)
        if self.record:
            self.recorder.start()
        self._heart = threading.Thread(target=self._heartbeat, name="gcs-heartbeat", daemon=True)
        self._heart.start()
        for i in range(self.config.n):
            self.procs.append(subprocess.Popen(self.vehicle_argv(i), env=self.vehicle_env(i)))
        for k in range(self.traffic_count):
            ring = self.keyring(keys.traffic_principal(k))
            env = {**self.env, KEYRING_ENV: ring.to_env()}
            self.traffic.append(subprocess.Popen(self.traffic_argv(k), env=env))
        return self

    def start(self) -> None:
        """Wait for every vehicle's heartbeat, then send START."""
        end = time.monotonic() + self.startup_timeout
        while not all(self.backend.alive()) or len(self._traffic_alive) < self.traffic_count:
            self.check()
            dead = [i for i, p in enumerate(self.procs) if p.poll() is not None]
            if dead:
                raise LaunchError(f"vehicle process {dead[0]} exited during startup")
            gone = [k for k, p in enumerate(self.traffic) if p.poll() is not None]
            if gone:
                raise LaunchError(f"traffic process {gone[0]} exited during startup")
            if time.monotonic() > end:
                missing = [i for i, ok in enumerate(self.backend.alive()) if not ok]
                silent = sorted(set(range(self.traffic_count)) - self._traffic_alive)
                what = f"vehicles {missing}" if missing else f"traffic {silent}"
                raise LaunchError(f"{what}: no heartbeat within startup timeout")
            time.sleep(0.05)
        self.backend.command("start")
        self._started = time.monotonic()

    def wait(self, duration: float | None = None, stop: StopRequest | None = None) -> None:
        """Run for ``duration`` [s, platform time] (forever if None) or until ``stop``."""
        stop = stop or threading.Event()
        scale = self.config.runtime.time_scale
        wall = None if duration is None else duration / scale
        while not stop.is_set():
            if wall is not None and time.monotonic() - self._started >= wall:
                return
            self.check()
            stop.wait(0.05)

    def check(self) -> None:
        """:class:`LaunchError` when a recorder failed (here, or a vehicle's)."""
        if self.recorder.error is not None:
            raise LaunchError(self.recorder.error)
        for i, p in enumerate(self.procs):
            if p.poll() == RECORDER_EXIT:
                raise LaunchError(
                    f"recorder of vehicle {i} failed: cannot write the bag into {self.bag}"
                )

    def stop(self) -> LaunchResult:
        """SIGTERM every vehicle and traffic process, wait ``grace`` s, SIGKILL the rest
        (``killed`` lists vehicles by index, traffic processes as ``n + k``)."""
        children = [*self.procs, *self.traffic]
        for p in children:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        end = time.monotonic() + self.grace
        killed = []
        for i, p in enumerate(children):
            try:
                p.wait(max(0.0, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
                killed.append(i)
        return LaunchResult(
            tuple(p.returncode for p in self.procs),
            tuple(killed),
            self.bag if self.bag.is_dir() else None,
            time.monotonic() - self._started,
            tuple(dict(m) for m in self.missed),
            tuple(p.returncode for p in self.traffic),
        )

    def __exit__(self, *exc: object) -> None:
        if any(p.poll() is None for p in (*self.procs, *self.traffic)):
            self.stop()
        self._beating.set()
        if self._heart is not None:
            self._heart.join()
        self.bus.__exit__()
        self.recorder.stop()


def launch(
    config_path: str | Path,
    *,
    duration: float | None = None,
    bag: str | Path | None = None,
    attach: Callable[[GcsBackend], AbstractContextManager[Any]] | None = None,
) -> LaunchResult:
    """Run the platform until ``duration`` [s, platform time] or SIGINT/SIGTERM.

    ``attach(backend)``, if given, is entered once the backend exists and left before the
    vehicles stop (the web GCS page: ``platoonlab.gcs.live.serve_backend``).
    """
    stop = SignalStop()
    previous = {s: signal.signal(s, stop.handler) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with Platform(config_path, bag=bag) as platform:
            with attach(platform.backend) if attach is not None else nullcontext() as page:
                url = getattr(page, "url", None)
                if url is not None:
                    print(f"GCS page: {url}", flush=True)
                platform.start()
                platform.wait(duration, stop)
            result = platform.stop()
            platform.check()  # a recorder that failed at the very end
            for line in result.deadline_summary():
                print(line, flush=True)
            return result
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
