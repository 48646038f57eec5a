"""``platoonlab crossval CONFIG [--json] [--plant-only]`` and ``crossval --random N``.

Runs :func:`platoonlab.sumo.crossval.cross_validate`: our law against Plexe's in SUMO and
the native engine against the co-simulation, and prints the agreement table (exit 1 when
a comparison disagrees beyond its tolerance). ``--random N`` runs N random scenarios of
:mod:`platoonlab.sumo.scenarios` instead of a config and prints one row per scenario.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from platoonlab.commands.progress import DelayedProgress
from platoonlab.errors import ConfigError

if TYPE_CHECKING:
    from platoonlab.sumo.crossval import Agreement

HELP = "Cross-validate in SUMO: our ploeg/acc against Plexe's, native engine vs co-simulation."


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, nargs="?", help="platoon config (TOML)")
    parser.add_argument("--json", action="store_true", help="print only the JSON document")
    parser.add_argument(
        "--plant-only",
        action="store_true",
        help="only the native engine vs the co-simulation (any controller)",
    )
    parser.add_argument(
        "--random", type=int, metavar="N", help="N random scenarios instead of a config"
    )
    parser.add_argument("--seed", type=int, default=0, help="seed of --random (default 0)")


def run(args: argparse.Namespace) -> int:
    if (args.config is None) == (args.random is None):
        raise ConfigError("crossval: give either CONFIG or --random N")
    if args.random is not None:
        if args.random < 1:
            raise ConfigError(f"--random: must be >= 1, got {args.random}")
        return _random(args)
    from platoonlab.config import load_config
    from platoonlab.sumo.crossval import cross_validate

    config = load_config(args.config)
    result = cross_validate(config, law=not args.plant_only)
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(f"{result}\n")
    return 0 if result.ok else 1


def _worst(agreement: Agreement) -> float:
    """The largest ``max_diff / tolerance`` over the signals (<= 1: agreement)."""
    return max(agreement.max_diff[s] / agreement.tolerance[s] for s in agreement.max_diff)


def _one(k: int, scenario: Any, quiet: bool) -> dict[str, Any]:
    """Cross-validate scenario ``k``; its row of the JSON (and, unless ``quiet``, its line)."""
    from platoonlab.sumo.crossval import cross_validate
    from platoonlab.sumo.scenarios import DT

    result = cross_validate(scenario.config())
    law = result.law
    row: dict[str, Any] = {
        "scenario": scenario.to_dict(),
        "ok": result.ok,
        "law_worst": _worst(law) if law is not None else 0.0,
        "plant_worst": _worst(result.plant),
        "law_max_diff": law.max_diff if law is not None else {},
        "plant_max_diff": result.plant.max_diff,
    }
    if not quiet:
        sc = scenario
        sys.stdout.write(
            f"{k:4d} {sc.kind:5s} N={sc.vehicles} tau={sc.tau:.3f} h={sc.headway:.3f}"
            f" delay={sc.delay_steps * DT:.2f} v0={sc.speed:5.2f} {sc.profile:9s}"
            f" law {row['law_worst']:.2g} plant {row['plant_worst']:.2g}"
            f" {'ok' if row['ok'] else 'DISAGREE'}\n"
        )
        sys.stdout.flush()
    return row


def _random(args: argparse.Namespace) -> int:
    import numpy as np

    from platoonlab.sumo.scenarios import draw

    rng = np.random.default_rng(args.seed)
    rows: list[dict[str, Any]] = []
    # Without --json every scenario prints its line; with it, a bar on stderr (a terminal).
    bar = DelayedProgress(args.random, "cross-validating in SUMO", eta=True, enabled=args.json)
    with bar.shown():
        for k in range(args.random):
            bar.count(k, args.random)
            rows.append(_one(k, draw(rng), args.json))
    law_worst = [r["law_worst"] for r in rows]
    plant_worst = [r["plant_worst"] for r in rows]
    failed = sum(not r["ok"] for r in rows)
    summary = {
        "scenarios": len(rows),
        "disagreements": failed,
        "law_worst": max(law_worst),
        "plant_worst": max(plant_worst),
    }
    if args.json:
        json.dump({"summary": summary, "runs": rows}, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(
            f"{summary['scenarios']} scenarios, {failed} disagreements; largest diff/tolerance:"
            f" law {summary['law_worst']:.3g}, plant {summary['plant_worst']:.3g}\n"
        )
    return 0 if failed == 0 else 1
