"""``platoonlab map CONFIG --x PATH=A:B:N --y PATH=A:B:N [-o FILE]``: exact stability maps."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

HELP = "exact string/internal stability over a grid of two parameters, with Theorem 1/2's region"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML)")
    parser.add_argument(
        "--x", required=True, help="x axis, PATH=START:STOP:NUM (e.g. controller.kp=0.01:0.5:101)"
    )
    parser.add_argument(
        "--y", required=True, help="y axis, PATH=START:STOP:NUM (e.g. controller.kv=0:2:101)"
    )
    parser.add_argument(
        "--criterion",
        default="error",
        metavar="NAME",
        help="string-stability criterion the map shades, as analyze's: error (default,"
        " ||E_i/E_(i-1)||∞ <= 1, i >= 2), position (||P_i/P_(i-1)||∞ <= 1, i >= 1),"
        " paper (||H_l||∞ <= 1/r_i) or all; the others are drawn as boundaries",
    )
    parser.add_argument(
        "--every-vehicle",
        action="store_true",
        help="--criterion paper: also the first followers, whose r_i = i < r (default: the"
        " design r only, as the paper); the other criteria always cover every follower",
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=Path("out/map.png"), help="figure (PNG); JSON beside it"
    )


def run(args: argparse.Namespace) -> int:
    from platoonlab.analysis.criteria import parse_criterion
    from platoonlab.analysis.laws import paper_law
    from platoonlab.analysis.maps import check_grid, parse_axis, stability_map
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.config import load_config
    from platoonlab.io.results import atomic_dir, check_output_file
    from platoonlab.plot import save

    config = load_config(args.config)
    criterion = parse_criterion(args.criterion)
    x = parse_axis(args.x, "--x")
    y = parse_axis(args.y, "--y")
    json_path = args.out.with_suffix(".json")
    check_output_file(args.out, "-o")
    check_output_file(json_path, "-o")
    method = check_grid(config, x, y)
    points = x.values.size * y.values.size
    what = f"mapping {points} points ({method})"
    progress = DelayedProgress(total=points, description=what)
    with progress.shown():
        smap = stability_map(
            config,
            x,
            y,
            criterion=criterion,
            every_vehicle=args.every_vehicle,
            progress=lambda stage, done, total: progress.update(f"{what}: {stage}", done, total),
        )
        progress.update("drawing the figure", points, points)
        fig = smap.plot()
        data = smap.to_dict()
        with atomic_dir(args.out.parent) as out:
            save({args.out.name: fig}, out, format="png")  # PNG whatever -o's suffix
            out.path(json_path.name).write_text(json.dumps(data) + "\n", encoding="utf-8")
    law = "" if config.controller.kind == "linear" else f", linearised {config.controller.kind!r}"
    others = ", ".join(
        f"{name} {100 * share:.1f}%"
        for name, share in data["fraction_by_criterion"].items()
        if name != criterion.value
    )
    print(
        f"{points} points ({smap.method}{law}): {100 * data['fraction_string_stable']:.1f}%"
        f" string stable under {criterion.value} ({data['criterion_definition']});"
        f" the others: {others}"
    )
    if smap.method == "sampled":
        if "fraction_ms_stable" in data:
            print(
                f"{100 * data['fraction_ms_stable']:.1f}% mean-square stable,"
                f" {100 * data['fraction_ms_string_stable']:.1f}% mean-square string stable"
                " (Bernoulli loss with hold)"
            )
        print("Theorem 1 + 2 are continuous-time: not drawn on a sampled map")
    elif paper_law(config):
        print(f"{100 * data['fraction_sufficient']:.1f}% inside Theorem 1 + 2's sufficient region")
    else:
        print("Theorem 1 + 2 are the paper's law's: not applicable")
    print(f"figure: {args.out}\ndata:   {json_path}")
    return 0
