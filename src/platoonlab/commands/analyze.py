"""``platoonlab analyze CONFIG [--json] [--plot FILE] [--strict]``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HELP = "Stability analysis: the paper's sufficient conditions next to exact verdicts."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML)")
    parser.add_argument(
        "--json", action="store_true", help="print only the JSON document to stdout"
    )
    parser.add_argument(
        "--plot", type=Path, metavar="FILE", help="write the magnitude-frequency figure"
    )
    parser.add_argument(
        "--strict",
        action="store_true",
        help="exit 1 unless exactly internally stable and string stable under --criterion",
    )
    parser.add_argument(
        "--continuous-only",
        action="store_true",
        help="skip the sampled-loop analysis of controller.rate / comms.rate configs",
    )
    parser.add_argument(
        "--criterion",
        default="error",
        metavar="NAME",
        help="string-stability criterion of --strict and the headline: error (default,"
        " ||E_i/E_(i-1)||∞ <= 1, i >= 2), position (||P_i/P_(i-1)||∞ <= 1, i >= 1),"
        " paper (||H_l||∞ <= 1/r_i) or all; every one is reported",
    )


def run(args: argparse.Namespace) -> int:
    from platoonlab.analysis import analyze
    from platoonlab.analysis.assess import check_size
    from platoonlab.analysis.criteria import parse_criterion
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.config import load_config
    from platoonlab.io.results import check_output_file

    criterion = parse_criterion(args.criterion)
    config = load_config(args.config)
    if args.plot is not None:
        from platoonlab.plot.files import image_format

        check_output_file(args.plot, "--plot")
        image_format(args.plot)  # an unknown suffix fails now, not after the analysis
    check_size(config)
    progress = DelayedProgress(total=3, description="analysing")
    with progress.shown():
        report = analyze(config, criterion, progress=progress.update)
        if not args.continuous_only:
            from platoonlab.analysis.sampled import with_sampled

            report = with_sampled(report)
        phases = []
        if config.maneuvers:  # a time-varying topology, analysed phase by phase
            from platoonlab.maneuver.phases import phase_reports

            phases = phase_reports(config, criterion)
    if args.plot is not None:
        from platoonlab.plot import save

        save(report.plot(), args.plot)
    if args.json:
        doc = report.to_dict()
        if config.maneuvers:
            doc["maneuvers"] = [ph.to_dict() for ph in phases]
        json.dump(doc, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(report.render())
        if phases:
            sys.stdout.write("maneuver phases (each phase's sub-platoon, analysed on its own):\n")
            for ph in phases:
                sys.stdout.write(f"  {ph.line()}\n")
        if args.plot is not None:
            sys.stdout.write(f"figure: {args.plot}\n")
    if args.strict and not (report.chosen.holds and report.internally_stable):
        return 1
    return 0
