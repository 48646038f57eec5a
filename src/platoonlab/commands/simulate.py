"""``platoonlab simulate CONFIG -o DIR``: run a config, write trajectory, summary and figures."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from platoonlab.config import load_config
from platoonlab.io.results import FORMATS

HELP = "simulate a platoon config; write trajectory, summary.json and figures"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", type=Path, help="platoon config (TOML)")
    parser.add_argument(
        "-o",
        "--output",
        type=Path,
        required=True,
        metavar="DIR",
        help="output folder (created if needed)",
    )
    parser.add_argument(
        "--format",
        choices=tuple(FORMATS),
        default="parquet",
        help="trajectory table format (default: parquet)",
    )
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument(
        "--engine",
        choices=("native", "sumo"),
        default=None,
        help="the compiled engine, or SUMO co-simulation (extra [sumo]; default: sim.engine)",
    )


OUTPUT_BYTES = 2 * 8 + 2 * 9 * 8
"""Bytes per vehicle and sample the output adds to the engine's: gap and spacing error,
the 9-column trajectory table and its writer's copy (float64 / int64)."""


def run(args: argparse.Namespace) -> int:
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.io.results import atomic_dir, check_output_dir, write_json, write_table
    from platoonlab.sim import simulate
    from platoonlab.sim.plan import check_memory

    config = load_config(args.config)
    check_output_dir(args.output, "-o")
    check_memory(config, per_sample=OUTPUT_BYTES)
    engine = args.engine or config.sim.engine
    started = time.perf_counter()
    progress = DelayedProgress(total=3, description="simulating")
    with progress.shown():
        result = _run_sumo(config) if engine == "sumo" else simulate(config)
        progress.step("writing trajectory")
        suffix, _ = FORMATS[args.format]
        with atomic_dir(args.output) as out:
            write_table(result.to_frame(), out.path(f"trajectory{suffix}"), args.format)
            write_json(result.summary(), out.path("summary.json"))
            if result.traffic is not None:
                write_table(result.traffic_frame(), out.path(f"traffic{suffix}"), args.format)
            progress.step("drawing figures")
            figures: list[Path] = []
            if not args.no_plots:
                from platoonlab.plot import save

                figures = save(result.plot(), out)
            progress.step("done")
    _report(result, args.output, suffix, figures, time.perf_counter() - started)
    return 0


def _run_sumo(config: Any) -> Any:
    """The co-simulation (imported here: without the extra it raises one clear line)."""
    from platoonlab import sumo

    return sumo.simulate(config, sumo.sumo_options(config.sumo, config.base_dir))


def _report_maneuvers(result: Any) -> None:
    """The maneuvers' lines: each one's outcome and messages, then each phase's verdicts."""
    from platoonlab.maneuver.phases import phase_reports

    for m in result.maneuver_summary()["maneuvers"]:
        state = f"DONE at {m['done_t']:g} s" if m["done"] else "NOT completed"
        print(
            f"MANEUVER {m['maneuver']}: {m['kind']} of slot {m['vehicle']} from"
            f" {m['start']:g} s, {state}"
        )
        print(f"  messages: {', '.join(m['messages']) or 'none'}")
    for ph in phase_reports(result.config):
        print(f"phase {ph.line()}")


def _report(result: Any, out: Path, suffix: str, figures: list[Path], elapsed: float) -> None:
    print(f"simulated {result.n} vehicles for {result.t[-1]:g} s in {elapsed:.2f} s")
    print(
        f"{'vehicle':>8} {'max|e| [m]':>11} {'rms e [m]':>10} {'min gap [m]':>12}"
        f" {'max|jerk| [m/s3]':>18}"
    )
    for m in result.vehicle_metrics[1:]:
        print(
            f"{m['vehicle']:>8} {m['max_abs_spacing_error']:>11.4f}"
            f" {m['rms_spacing_error']:>10.4f} {m['min_gap']:>12.4f}"
            f" {m['max_abs_jerk']:>18.4f}"
        )
    amp = result.amplification()
    if amp["l2"]:
        fmt = ", ".join("-" if x is None else f"{x:.3f}" for x in amp["l2"])
        print(f"string amplification ||e_i||_2/||e_(i-1)||_2 (i >= 2): {fmt}")
    for ev in result.collisions:
        who = f"vehicle {ev['vehicle']}" if ev["vehicle"] is not None else "the intruder"
        hit = f"vehicle {ev['predecessor']}" if ev["predecessor"] is not None else "the intruder"
        if ev.get("intruder") is not None:
            who, hit = (
                (who, f"intruder {ev['intruder']}")
                if ev["vehicle"] is not None
                else (f"intruder {ev['intruder']}", hit)
            )
        print(f"COLLISION at t = {ev['t']:g} s: {who} hit {hit} (gap {ev['gap']:.3f} m)")
    if result.stopped_early:
        print("the run stopped at the first collision (sim.stop_on_collision = true)")
    for ep in result.fallback:
        end = "end" if ep["end"] is None else f"{ep['end']:g} s"
        print(f"fallback: vehicle {ep['vehicle']} from {ep['start']:g} s to {end}")
    if result.safety_departure is not None:
        print(f"safety supervisor: on, {len(result.interventions)} intervention(s)")
    for ep in result.interventions:
        size = (
            "a non-finite law"
            if ep["max_departure"] is None
            else (f"max |u - u_nominal| {ep['max_departure']:.3f} m/s2")
        )
        print(
            f"SAFETY intervention: vehicle {ep['vehicle']} at t = {ep['start']:g} s for"
            f" {ep['duration']:.2f} s, {size}"
        )
    if result.detections is not None:
        from platoonlab.step.gapcheck import event_line  # numba: only when it is on

        faults = len(result.config.faults)
        print(f"gap check: on, {faults} fault(s) injected, {len(result.detections)} detection(s)")
        for event in result.detections:
            print(f"GAP CHECK {event_line(event)}")
    if result.lanes is not None:
        _report_maneuvers(result)
    print(f"trajectory: {out / ('trajectory' + suffix)}")
    print(f"summary:    {out / 'summary.json'}")
    if result.traffic is not None:
        print(f"traffic:    {out / ('traffic' + suffix)}")
    for path in figures:
        print(f"figure:     {path}")
    sys.stdout.flush()
