"""``platoonlab design CONFIG [-o DESIGNED.toml] [--objective ...] [--robust ...] [--json]``."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
from pathlib import Path

from platoonlab.errors import ConfigError, InputError

HELP = "find the gains (and shortest headway) that are exactly string and internally stable"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML), homogeneous MPF")
    parser.add_argument(
        "-o", "--out", type=Path, help="designed config (default: out/<config>.designed.toml)"
    )
    parser.add_argument(
        "--objective",
        default="headway",
        choices=("headway", "margin"),
        help="headway: the shortest feasible h (default); margin: best margins at the config's h",
    )
    parser.add_argument(
        "--criterion",
        default="all",
        metavar="NAME",
        help="string-stability criterion to meet: error, position, paper or all (default)",
    )
    parser.add_argument(
        "--bound",
        action="append",
        default=[],
        metavar="NAME=LO:HI",
        help="search box of kp, kv, ka or h (default kp=0.01:2 kv=0.01:3 ka=0:2 h=0.05:5);"
        " LO = HI fixes it",
    )
    parser.add_argument(
        "--robust",
        action="append",
        default=[],
        metavar="PATH=LO:HI",
        help="every verdict must hold over the range: vehicle.tau, comms.delay, platoon.vehicles",
    )
    parser.add_argument(
        "--min-delay-margin",
        type=float,
        default=0.0,
        metavar="S",
        help="the exact whole-platoon delay margin must reach S seconds",
    )
    parser.add_argument(
        "--min-margin",
        type=float,
        default=0.0,
        metavar="M",
        help="required relative string margin 1 - norm/bound (default 0)",
    )
    parser.add_argument(
        "--weights",
        default="string=1,delay=1,peak=1",
        help="margin objective J = string m_s + delay m_d - peak (||P_(N-1)/P_0||∞ - 1)",
    )
    parser.add_argument(
        "--resolution", type=int, default=10, help="coarse grid points per gain (default 10)"
    )
    parser.add_argument(
        "--gains",
        default="auto",
        choices=("auto", "shared", "per-vehicle"),
        help="one (kp, kv, ka) for all (shared), one per follower designed front to back"
        " (per-vehicle), or shared then per-vehicle if no shared design exists (auto, default)",
    )
    parser.add_argument(
        "--max-spacing-error",
        type=float,
        metavar="M",
        help="a constraint of the search: the designed config, simulated with its own leader"
        " profile (e.g. a braking), must keep every |spacing error| <= M metres; every"
        " candidate that meets the exact verdicts is simulated (one batch per search stage)",
    )
    parser.add_argument("--plot", type=Path, metavar="FILE", help="figure of the feasible region")
    parser.add_argument("--json", action="store_true", help="print only the JSON document")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def _weights(text: str) -> dict[str, float]:
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        key, sep, value = part.partition("=")
        if not sep or key not in ("string", "delay", "peak"):
            raise ConfigError(f"--weights: expected string=W,delay=W,peak=W, got {text!r}")
        try:
            out[key] = float(value)
        except ValueError:
            raise ConfigError(f"--weights: {key} must be a number, got {value!r}") from None
    return out


def _check_writable(path: Path, option: str) -> None:
    """Fail now, before minutes of search, if ``path`` cannot be written."""
    parent = path.parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir() or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"{option} {path}: {probe} is not a writable directory")
    if path.is_dir():
        raise InputError(f"{option} {path}: is a directory")


def _write_atomically(path: Path, text: str) -> None:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        Path(tmp).chmod(0o644)
        Path(tmp).replace(path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the designed config: {exc.strerror}") from None


def run(args: argparse.Namespace) -> int:
    from platoonlab.analysis.criteria import parse_criterion
    from platoonlab.analysis.design import design
    from platoonlab.analysis.design_problem import (
        DEFAULT_BOUNDS,
        DesignProblem,
        GainMode,
        Objective,
        Weights,
        parse_bound,
        parse_robust,
    )
    from platoonlab.analysis.design_report import render, to_dict, toml_text
    from platoonlab.commands.design_sim import check as check_simulation
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.config import load_config

    config = load_config(args.config)
    bounds = dict(DEFAULT_BOUNDS)
    for text in args.bound:
        name, lo, hi = parse_bound(text)
        bounds[name] = (lo, hi)
    if args.resolution < 3:
        raise ConfigError(f"--resolution: must be >= 3, got {args.resolution}")
    if args.min_margin < 0:
        raise ConfigError(f"--min-margin: must be >= 0, got {args.min_margin}")
    if args.min_delay_margin < 0:
        raise ConfigError(f"--min-delay-margin: must be >= 0, got {args.min_delay_margin}")
    limit = args.max_spacing_error
    if limit is not None and not (math.isfinite(limit) and limit > 0):
        raise ConfigError(f"--max-spacing-error: must be finite and > 0, got {limit}")
    problem = DesignProblem(
        config=config,
        criterion=parse_criterion(args.criterion),
        objective=Objective(args.objective),
        bounds=bounds,
        robust=tuple(parse_robust(t) for t in args.robust),
        min_delay_margin=args.min_delay_margin,
        min_margin=args.min_margin,
        weights=Weights(**_weights(args.weights)),
        resolution=args.resolution,
        gains=GainMode(args.gains),
        max_spacing_error=limit,
    )
    out = args.out or Path("out") / f"{args.config.stem}.designed.toml"
    _check_writable(out, "-o")
    if args.plot is not None:
        from platoonlab.plot.files import image_format

        _check_writable(args.plot, "--plot")
        image_format(args.plot)  # an unknown suffix fails now, not after the search
    bar = DelayedProgress(None, "design: searching", enabled=not (args.no_progress or args.json))

    def say(msg: str) -> None:
        bar.say(f"design: {msg}")

    with bar.shown():
        result = design(problem, progress=say)
        simulated = None
        if result.feasible:
            say("simulating the designed config's leader profile")
            simulated = check_simulation(result.config, limit)
        feasible = result.feasible and (simulated is None or simulated.holds)
        figure = None
        if args.plot is not None and not result.design.point.vehicles:
            say("mapping the feasible region")
            figure = result.plot()
    if feasible:
        _write_atomically(out, toml_text(result))
    if figure is not None:
        from platoonlab.plot import save

        save(figure, args.plot)
    if args.json:
        doc = to_dict(result)
        doc["simulation"] = None if simulated is None else simulated.to_dict()
        if simulated is not None and not simulated.holds:
            doc["feasible"] = False
            doc["reason"] = simulated.reason
        doc["written"] = str(out) if feasible else None
        json.dump(doc, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(render(result))
        if simulated is not None:
            sys.stdout.write(simulated.line())
        if feasible:
            sys.stdout.write(f"designed config: {out}\n")
        elif simulated is not None:
            sys.stdout.write("not written: the exact design does not pass the simulation\n")
        if figure is not None:
            sys.stdout.write(f"figure: {args.plot}\n")
        elif args.plot is not None:
            sys.stdout.write("no figure: the feasible-region figure is for shared gains\n")
    return 0 if feasible else 1
