"""``platoonlab identify RECORDING [-o CONFIG]``: tau, V2V delay/loss and noise from a run."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "identify each vehicle's tau, the V2V delay and loss and the sensor noise of a recording"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "recording", type=Path, help="ROS 1 .bag, rosbag2 folder/.mcap/.db3, folder of bags, .csv"
    )
    parser.add_argument(
        "-o", "--output", type=Path, metavar="CONFIG", help="write the identified config (TOML)"
    )
    parser.add_argument(
        "-c",
        "--config",
        type=Path,
        metavar="BASE",
        help="base config: its [experiment] topic map and every value not identified"
        " (default: the paper's experiment, topology from the recorded links)",
    )
    parser.add_argument(
        "--estimate-offsets",
        action="store_true",
        help="estimate the vehicles' clock offsets (default: [experiment] clock_offsets)",
    )
    parser.add_argument("--json", type=Path, metavar="FILE", help="also write the findings as JSON")


def run(args: argparse.Namespace) -> int:
    from platoonlab.config import ExperimentSection, load_config, loads
    from platoonlab.experiment.align import align
    from platoonlab.experiment.compare import replay
    from platoonlab.experiment.identified import render, to_toml
    from platoonlab.experiment.identify import identify
    from platoonlab.io.recording_reader import read_recording
    from platoonlab.io.results import atomic_dir, check_output_file, write_json

    base = load_config(args.config) if args.config is not None else None
    # Every output is checked before the (long) reading and identification.
    if args.output is not None:
        check_output_file(args.output, "-o")
        check_output_file(args.output.with_name(f"{args.output.stem}_leader.csv"), "-o")
    if args.json is not None:
        check_output_file(args.json, "--json")
    section = base.experiment if base is not None else ExperimentSection()
    rec = read_recording(args.recording, section, n=base.n if base is not None else None)
    aligned = align(rec, section, estimate=args.estimate_offsets)
    ident = identify(rec, aligned)
    duration = float(aligned.t[-1] - aligned.t[0])
    print(ident)
    if args.output is not None:
        # The recorded leader, as a trajectory next to the config, makes `simulate` of the
        # identified config replay this very run.
        leader = f"{args.output.stem}_leader.csv"
        plan = replay(loads(to_toml(ident, base, duration)), aligned, leader)
        with atomic_dir(args.output.parent) as out:
            csv = out.path(leader)
            csv.write_text(plan.csv, encoding="utf-8")
            # Check the config against the CSV just written (still under its temp name).
            segment = {**plan.updates["leader.segments"][0], "file": str(csv.resolve())}
            to_toml(ident, base, duration, {**plan.updates, "leader.segments": [segment]})
            text = render(ident, base, duration, plan.updates)
            out.path(args.output.name).write_text(text, encoding="utf-8")
        print(f"wrote {args.output} and {leader} (the leader: {plan.source})", file=sys.stderr)
    if args.json is not None:
        with atomic_dir(args.json.parent) as out:
            write_json(ident.to_dict(), out.path(args.json.name))
    return 0
