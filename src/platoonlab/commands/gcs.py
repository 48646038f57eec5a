"""``platoonlab gcs``: the ground control station page, live or replaying a bag.

- ``platoonlab gcs CONFIG``: launch the platoon's vehicle processes and serve the page;
  the page's Start button starts the scenario (``--start`` sends START at once);
- ``platoonlab gcs CONFIG --attach``: serve the page for a platoon already running with
  explicit ``[runtime] vehicle_listen`` endpoints and a shared key;
- ``platoonlab gcs --replay BAG [--config CONFIG]``: play a recorded run (pause, speed).

The page binds ``[runtime] gcs_host``:``gcs_port`` (127.0.0.1:8765 by default); it runs
until Ctrl-C, SIGTERM or ``--duration`` seconds (wall clock). Its address is printed with
a fresh access token, ``GCS page: http://127.0.0.1:8765/#token=...``, as Jupyter prints
its own (:mod:`platoonlab.gcs.access`).
"""

from __future__ import annotations

import argparse
import contextlib
import sys
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from platoonlab.config import Config
    from platoonlab.gcs.server import GcsServer
    from platoonlab.runtime.bus import Bus

HELP = "serve the ground control station page (live platoon, or --replay a bag)"

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8765


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, nargs="?", default=None, help="platoon config (TOML)")
    parser.add_argument("--replay", type=Path, default=None, metavar="BAG", help="play a bag")
    parser.add_argument("--speed", type=float, default=1.0, help="replay speed [-] (default 1)")
    parser.add_argument(
        "--attach", action="store_true", help="join a running platoon instead of launching one"
    )
    parser.add_argument("--start", action="store_true", help="send START once all are alive")
    parser.add_argument("--bag", type=Path, default=None, help="record the launched run here")
    parser.add_argument("--host", default=None, help="address of the page (default 127.0.0.1)")
    parser.add_argument("--port", type=int, default=None, help="port of the page (0: any free)")
    parser.add_argument(
        "--duration", type=float, default=None, help="stop after this many seconds (wall clock)"
    )
    parser.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=8766,
        default=None,
        metavar="PORT",
        help="also publish the live topics for Foxglove (needs the [foxglove] extra; port 8766)",
    )


def run(args: argparse.Namespace) -> int:
    from platoonlab.config import load_config
    from platoonlab.errors import ConfigError

    if args.replay is None and args.config is None:
        raise ConfigError("gcs: give a CONFIG (live platoon) or --replay BAG")
    if args.duration is not None and args.duration <= 0:
        raise ConfigError(f"--duration: must be > 0 s, got {args.duration}")
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        raise ConfigError(f"--foxglove: must be a port in 0..65535, got {args.foxglove}")
    if args.port is not None and not 0 <= args.port <= 65535:
        raise ConfigError(f"--port: must be in 0..65535, got {args.port}")
    config = load_config(args.config) if args.config is not None else None
    rt = config.runtime if config is not None else None
    host = args.host or (rt.gcs_host if rt is not None else DEFAULT_HOST)
    port = args.port if args.port is not None else (rt.gcs_port if rt is not None else DEFAULT_PORT)
    if args.replay is not None:
        return _replay(args, config, host, port)
    if args.attach:
        return _attach(args, host, port)
    return _launch(args, host, port)


def _serve(server: GcsServer, duration: float | None) -> None:
    print(f"GCS page: {server.url}", flush=True)
    print(
        "  open it with its #token: the page's access credential for this run"
        " (its data and commands are refused without it)",
        flush=True,
    )
    server.wait(duration)


def _replay(args: argparse.Namespace, config: Config | None, host: str, port: int) -> int:
    from platoonlab.gcs.platoon import default_thresholds
    from platoonlab.gcs.replay import ReplaySource, load
    from platoonlab.gcs.server import GcsServer

    recording = load(args.replay)
    if config is not None:
        source = ReplaySource(
            recording,
            lengths=[v.length for v in config.vehicles],
            heartbeat_timeout=config.runtime.heartbeat_timeout,
            thresholds=default_thresholds(config),
            speed=args.speed,
        )
    else:
        source = ReplaySource(recording, speed=args.speed)
    print(
        f"replaying {recording.path}: {len(recording.messages)} messages,"
        f" {recording.vehicles} vehicles, {recording.duration:.1f} s"
    )
    with GcsServer(source, host=host, port=port) as server:
        _serve(server, args.duration)
    return 0


def _launch(args: argparse.Namespace, host: str, port: int) -> int:
    from platoonlab.gcs.live import serve_backend
    from platoonlab.runtime.launch import LaunchError, Platform

    with Platform(args.config, bag=args.bag) as platform, contextlib.ExitStack() as stack:
        _foxglove(stack, platform.bus, platform.config, host, args.foxglove)
        with serve_backend(platform.backend, host, port) as server:
            if not platform.backend.wait_alive(platform.startup_timeout):
                raise LaunchError("vehicles: no heartbeat from every vehicle within the timeout")
            if args.start:
                platform.backend.command("start")
            _serve(server, args.duration)
        result = platform.stop()
    if not result.clean:
        print(f"vehicle processes did not all exit cleanly: {result}", file=sys.stderr)
        return 1
    return 0


def _attach(args: argparse.Namespace, host: str, port: int) -> int:
    from platoonlab.config import load_config
    from platoonlab.errors import ConfigError
    from platoonlab.gcs.backend import GcsBackend
    from platoonlab.gcs.live import serve_backend
    from platoonlab.runtime.auth import resolve_key
    from platoonlab.runtime.bus import Bus

    config = load_config(args.config)
    rt = config.runtime
    if rt.vehicle_listen is None:
        raise ConfigError(
            "runtime.vehicle_listen: --attach needs the vehicles' endpoints"
            " (or run `platoonlab gcs CONFIG` to launch the platoon with the page)"
        )
    key = resolve_key(rt.key, rt.key_env)
    listen = [rt.gcs_listen] if rt.gcs_listen else []
    with contextlib.ExitStack() as stack:
        bus = stack.enter_context(
            Bus(listen, [*rt.vehicle_listen, *rt.connect], key, multicast=rt.multicast_scouting)
        )
        _foxglove(stack, bus, config, host, args.foxglove)
        server = stack.enter_context(serve_backend(GcsBackend(config, bus), host, port))
        _serve(server, args.duration)
    return 0


def _foxglove(
    stack: contextlib.ExitStack, bus: Bus, config: Config, host: str, port: int | None
) -> None:
    if port is None:
        return
    from platoonlab.gcs.foxglove import FoxgloveBridge

    bridge = stack.enter_context(FoxgloveBridge(bus, config.runtime.platoon_id, host, port))
    print(f"Foxglove: ws://{host}:{bridge.port}", flush=True)
