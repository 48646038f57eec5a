"""``platoonlab compare CONFIG RECORDING [-o DIR]``: the experiment against its simulation."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "compare a recorded run with the simulation of its config (errors, figures)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML) with [experiment]")
    parser.add_argument(
        "recording", type=Path, help="ROS 1 .bag, rosbag2 folder/.mcap/.db3, folder of bags, .csv"
    )
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="DIR",
        help="write comparison.json and the figures here (created if needed)",
    )
    parser.add_argument(
        "--estimate-offsets",
        action="store_true",
        help="estimate the vehicles' clock offsets (default: [experiment] clock_offsets)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from platoonlab.config import load_config
    from platoonlab.experiment.align import align
    from platoonlab.experiment.compare import compare
    from platoonlab.io.recording_reader import read_recording

    config = load_config(args.config)
    if args.output is not None:
        from platoonlab.io.results import check_output_dir

        check_output_dir(args.output, "-o")
    rec = read_recording(args.recording, config.experiment, n=config.n)
    lengths = np.array([v.length for v in config.vehicles])
    aligned = align(rec, config.experiment, lengths, estimate=args.estimate_offsets)
    result = compare(config, aligned, source=str(args.recording))
    print(result)
    if args.output is not None:
        from platoonlab.io.results import atomic_dir, write_json
        from platoonlab.plot import save

        figures = {} if args.no_plots else result.plot()
        with atomic_dir(args.output) as out:
            write_json(result.to_dict(), out.path("comparison.json"))
            save(figures, out)
        print(f"wrote {args.output}/comparison.json and {len(figures)} figures", file=sys.stderr)
    return 0
