"""``platoonlab check CONFIG [--json]``: validate a config or sweep file, analyse nothing.

Every table is validated as the other commands would (:func:`platoonlab.config.parse`),
then the subsystem tables the file sets are resolved as far as they can be without their
extras: ``[ros1]`` for every vehicle (:func:`platoonlab.ros1.settings.robot`) and the
``[sumo]`` network file. A sweep file (``base`` and ``[axes]``) is planned as ``sweep``
plans it, its base config included. A valid file prints a one-paragraph summary (or, with
``--json``, one JSON object) and exits 0; a bad one is one line ``platoonlab: ...`` and
exit 2.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from platoonlab.config import Config

HELP = "Validate a config (or a sweep file) without analysing or simulating it."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config or sweep file (TOML)")
    parser.add_argument(
        "--json", action="store_true", help="print only the JSON document to stdout"
    )


def is_sweep(doc: dict[str, Any]) -> bool:
    """A sweep file names its base config; a platoon config has no ``base`` key."""
    return "base" in doc and "platoon" not in doc


def check_subsystems(config: Config) -> None:
    """Resolve the subsystem tables the file sets; :class:`ConfigError` names the key."""
    from platoonlab.errors import ConfigError

    tables = config.raw.tables
    if "ros1" in tables:
        from platoonlab.ros1 import settings

        for index in range(config.n):
            settings.robot(config.ros1, index, config.n)
    net = config.sumo.net
    if net is not None:
        path = Path(net)
        if not path.is_absolute():
            path = config.base_dir / path
        if not path.is_file():
            raise ConfigError(f"sumo.net: no such network file {str(path)!r}")


def run(args: argparse.Namespace) -> int:
    from platoonlab.config import parse, read_document
    from platoonlab.config.summary import Summary

    doc = read_document(args.config)
    source = args.config.resolve()
    sweep: dict[str, Any] | None = None
    if is_sweep(doc):
        from platoonlab.sweep.spec import parse_sweep

        spec = parse_sweep(doc, source=source)
        config = spec.base
        sweep = {
            "runs": len(spec.runs),
            "axes": {path: len(values) for path, values in spec.axes.items()},
            "random_axes": list(spec.random_axes),
            "repetitions": spec.repetitions,
        }
    else:
        config = parse(doc, source=source)
    check_subsystems(config)
    name = str(args.config) if sweep is None else str(config.source)
    summary = Summary.of(config, source=name)
    if args.json:
        out: dict[str, Any] = {
            "valid": True,
            "kind": "config" if sweep is None else "sweep",
            "config": summary.to_dict(),
        }
        if sweep is not None:
            out["sweep"] = sweep
        json.dump(out, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
        return 0
    text = summary.render()
    if sweep is not None:
        axes = ", ".join(f"{path} ({n} values)" for path, n in sweep["axes"].items())
        text = (
            f"{args.config}: valid sweep of {sweep['runs']} runs over {axes},"
            f" {sweep['repetitions']} repetitions each. Base {text}"
        )
    sys.stdout.write(text + "\n")
    return 0
