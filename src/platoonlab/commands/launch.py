"""``platoonlab launch CONFIG [--duration S] [--bag DIR]``: run the platoon in real time.

The options are checked before any vehicle process starts: ``--duration`` must be a finite
number of seconds > 0, and ``--bag`` must name a new or empty folder that can be created
and written (an existing file, a folder holding other files, or a place that cannot be
written is refused).
"""

from __future__ import annotations

import argparse
import json
import math
import tempfile
from pathlib import Path

from platoonlab.config import load_config
from platoonlab.errors import ConfigError, InputError

HELP = "run the platoon as real-time vehicle processes over Zenoh, with the GCS backend"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML)")
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="platform time to run [s] (default: sim.duration; Ctrl-C or SIGTERM stop earlier)",
    )
    parser.add_argument(
        "--bag", type=Path, default=None, metavar="DIR", help="record a rosbag2 (MCAP) run here"
    )
    parser.add_argument(
        "--gcs",
        action="store_true",
        help="also serve the GCS page at [runtime] gcs_host:gcs_port",
    )


def run(args: argparse.Namespace) -> int:
    from platoonlab.runtime.launch import launch

    config = load_config(args.config)
    duration = args.duration if args.duration is not None else config.sim.duration
    if not (math.isfinite(duration) and duration > 0):
        raise ConfigError(f"--duration: must be a finite number of seconds > 0, got {duration}")
    if args.bag is not None:
        check_bag(args.bag)
    attach = None
    if args.gcs:
        from platoonlab.gcs.live import serve_backend

        attach = serve_backend
    result = launch(args.config, duration=duration, bag=args.bag, attach=attach)
    codes = ", ".join(f"{i}: {rc}" for i, rc in enumerate(result.returncodes))
    print(f"ran {result.wall_time:.1f} s wall clock; vehicle exit status {codes}")
    if result.killed:
        print(f"killed after the grace period: vehicles {list(result.killed)}")
    if result.bag is not None:
        for i in range(config.n):
            summary = result.bag / f"vehicle{i}" / "summary.json"
            if summary.is_file():
                loops = json.loads(summary.read_text())["loops"]
                for name, s in loops.items():
                    print(
                        f"vehicle {i} {name}: period {s['mean'] * 1e3:.1f} ms"
                        f" ± {s['std'] * 1e3:.1f} ms (platform time)"
                    )
        print(f"bag: {result.bag}")
    return 0 if result.clean else 1


def check_bag(bag: Path) -> None:
    """Raise one line unless ``bag`` is a new or empty folder that can be written.

    Nothing is created: writability is probed with a temporary file in the nearest
    existing folder (permission bits alone would not tell a root user or a read-only
    file system apart).
    """
    if bag.exists():
        if not bag.is_dir():
            raise InputError(f"--bag: {bag} exists and is not a folder")
        try:
            used = any(bag.iterdir())
        except OSError as exc:
            raise InputError(f"--bag: cannot read {bag}: {exc.strerror or exc}") from None
        if used:
            raise InputError(f"--bag: {bag} exists and is not empty; choose a new folder")
    parent = bag
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InputError(f"--bag: cannot create {bag}: {parent} is not a folder")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise InputError(f"--bag: cannot write to {parent}: {exc.strerror or exc}") from None
