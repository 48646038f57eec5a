"""``platoonlab launch CONFIG [--duration S] [--bag DIR]``: run the platoon in real time."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from platoonlab.config import load_config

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
