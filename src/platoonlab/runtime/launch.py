"""``platoonlab launch``: one OS process per vehicle, the GCS backend in the launcher.

:class:`Platform` picks the Zenoh endpoints (``[runtime]``, else free loopback TCP ports),
the key (``[runtime] key``, the ``key_env`` variable, else a fresh one handed to the
children through that variable, never on the command line), starts the vehicle processes,
waits for their heartbeats, sends START and, at the end (``duration`` of platform time,
SIGINT/SIGTERM or :meth:`Platform.stop`), sends SIGINT to every child, waits for clean
exits and kills only what does not exit within ``grace`` seconds::

    with Platform(config_path, bag="run1") as platform:
        platform.start()
        platform.wait(duration=20.0)        # platform time
        platform.backend.command("estop")
        result = platform.stop()            # LaunchResult: exit codes, bag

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
from platoonlab.runtime.auth import new_key, resolve_key
from platoonlab.runtime.bus import Bus
from platoonlab.runtime.gcs import GcsBackend
from platoonlab.runtime.recorder import Recorder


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

    @property
    def clean(self) -> bool:
        """Every vehicle process exited by itself with status 0."""
        return not self.killed and all(rc == 0 for rc in self.returncodes)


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
        self.env = dict(os.environ)
        if rt.key is None and not self.env.get(rt.key_env):
            self.env[rt.key_env] = new_key()
        key = resolve_key(rt.key, rt.key_env, self.env)
        self.recorder = Recorder(self.bag / "gcs", rt.bag_segment)
        self.bus = Bus(
            [self.endpoints.gcs],
            [*self.endpoints.vehicles, *rt.connect],
            key,
            multicast=rt.multicast_scouting,
            record=self.recorder.write,
        )
        self.procs: list[subprocess.Popen[bytes]] = []
        self.backend: GcsBackend
        self._started = time.monotonic()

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
        if self.record:
            self.recorder.start()
        for i in range(self.config.n):
            self.procs.append(subprocess.Popen(self.vehicle_argv(i), env=self.env))
        return self

    def start(self) -> None:
        """Wait for every vehicle's heartbeat, then send START."""
        end = time.monotonic() + self.startup_timeout
        while not all(self.backend.alive()):
            dead = [i for i, p in enumerate(self.procs) if p.poll() is not None]
            if dead:
                raise LaunchError(f"vehicle process {dead[0]} exited during startup")
            if time.monotonic() > end:
                missing = [i for i, ok in enumerate(self.backend.alive()) if not ok]
                raise LaunchError(f"vehicles {missing}: no heartbeat within startup timeout")
            time.sleep(0.05)
        self.backend.command("start")
        self._started = time.monotonic()

    def wait(self, duration: float | None = None, stop: threading.Event | None = None) -> None:
        """Run for ``duration`` [s, platform time] (forever if None) or until ``stop``."""
        stop = stop or threading.Event()
        scale = self.config.runtime.time_scale
        wall = None if duration is None else duration / scale
        while not stop.is_set():
            if wall is not None and time.monotonic() - self._started >= wall:
                return
            stop.wait(0.05)

    def stop(self) -> LaunchResult:
        """SIGINT every vehicle process, wait ``grace`` s, SIGKILL the rest."""
        for p in self.procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        end = time.monotonic() + self.grace
        killed = []
        for i, p in enumerate(self.procs):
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
        )

    def __exit__(self, *exc: object) -> None:
        if any(p.poll() is None for p in self.procs):
            self.stop()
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
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        with Platform(config_path, bag=bag) as platform:
            with attach(platform.backend) if attach is not None else nullcontext() as page:
                url = getattr(page, "url", None)
                if url is not None:
                    print(f"GCS page: {url}", flush=True)
                platform.start()
                platform.wait(duration, stop)
            return platform.stop()
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
