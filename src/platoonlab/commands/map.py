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
        "--every-vehicle",
        action="store_true",
        help="also the first followers, whose r_i = i < r (default: the design r only)",
    )
    parser.add_argument(
        "-o", "--out", type=Path, default=Path("out/map.png"), help="figure (PNG); JSON beside it"
    )


def run(args: argparse.Namespace) -> int:
    from platoonlab.analysis.maps import check_grid, parse_axis, stability_map
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.config import load_config
    from platoonlab.io.results import atomic_dir, check_output_file
    from platoonlab.plot import save

    config = load_config(args.config)
    x = parse_axis(args.x, "--x")
    y = parse_axis(args.y, "--y")
    json_path = args.out.with_suffix(".json")
    check_output_file(args.out, "-o")
    check_output_file(json_path, "-o")
    method = check_grid(config, x, y)
    points = x.values.size * y.values.size
    what = f"mapping {points} points ({method})"
    progress = DelayedProgress(total=points if method == "interconnection" else 1, description=what)
    with progress.shown():
        smap = stability_map(
            config,
            x,
            y,
            every_vehicle=args.every_vehicle,
            progress=lambda done, total: progress.update(what, done, total),
        )
        progress.update("drawing the figure", points, points)
        fig = smap.plot()
        data = smap.to_dict()
        with atomic_dir(args.out.parent) as out:
            save({args.out.name: fig}, out, format="png")  # PNG whatever -o's suffix
            out.path(json_path.name).write_text(json.dumps(data) + "\n", encoding="utf-8")
    if smap.criterion == "error":
        print(
            f"{points} points ({smap.method}, linearised {config.controller.kind!r}): "
            f"{100 * data['fraction_string_stable']:.1f}% exactly string stable"
            " (||E_i/E_(i-1)||∞ <= 1); Theorem 1 + 2 are the paper's law's"
        )
    else:
        print(
            f"{points} points ({smap.method}): "
            f"{100 * data['fraction_string_stable']:.1f}% exactly string stable, "
            f"{100 * data['fraction_sufficient']:.1f}% inside Theorem 1 + 2's sufficient region"
        )
    print(f"figure: {args.out}\ndata:   {json_path}")
    return 0
