"""``platoonlab sweep SWEEP.toml [-o DIR]``: Monte-Carlo and grid sweeps, resumable.

Everything that can be checked is checked before the first run: the sweep file (types,
finite numbers, the number of runs, the ``[plot]`` metric), the options, and the results
folder (created, writable, not used by another sweep). Ctrl-C stops the workers at once and
keeps every finished chunk; the same command then resumes the sweep.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HELP = "run a sweep file (grids, lists, random samples, repetitions) locally or on Dask"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep", type=Path, help="sweep file (TOML)")
    parser.add_argument(
        "-o", "--out", type=Path, default=None, help="results folder (default: out/<sweep name>)"
    )
    parser.add_argument(
        "--executor", default=None, help="local (default), dask or serial (in this process)"
    )
    parser.add_argument("--workers", type=int, default=None, help="local processes (all cores)")
    parser.add_argument("--scheduler", default=None, help="Dask scheduler, tcp://HOST:8786")
    parser.add_argument(
        "--dask-local", type=int, default=None, metavar="N", help="start a local Dask cluster"
    )
    parser.add_argument(
        "--chunk", type=int, default=64, help="runs per task (64: one lockstep block)"
    )
    parser.add_argument(
        "--keep", choices=["trajectories"], default=None, help="also keep every trajectory"
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from platoonlab.commands.progress import DelayedProgress
    from platoonlab.errors import ConfigError, Interrupted
    from platoonlab.sweep import load_sweep, make_executor, run_sweep

    if args.chunk < 1:
        raise ConfigError(f"--chunk: must be >= 1, got {args.chunk}")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers: must be >= 1, got {args.workers}")
    if args.dask_local is not None and args.dask_local < 1:
        raise ConfigError(f"--dask-local: must be >= 1, got {args.dask_local}")
    spec = load_sweep(args.sweep)
    name = args.executor or ("dask" if args.scheduler or args.dask_local else "local")
    workers = args.dask_local if name == "dask" else args.workers
    executor = make_executor(name, workers=workers, scheduler=args.scheduler)
    out = args.out or Path("out") / args.sweep.stem
    counts = [0, len(spec.runs)]
    bar = DelayedProgress(len(spec.runs), "sweep", eta=True, enabled=not args.no_progress)

    def record(done: int, total: int) -> None:
        counts[:] = [done, total]
        bar.count(done, total)

    try:
        with bar.shown():
            result = run_sweep(
                spec,
                out,
                executor,
                chunk_size=args.chunk,
                keep_trajectories=args.keep == "trajectories",
                progress=record,
            )
    except KeyboardInterrupt:
        done, total = counts
        raise Interrupted(
            f"interrupted: {done} of {total} runs are stored in {out}; the same command"
            " resumes the sweep"
        ) from None
    print(
        f"{len(result.frame)} runs in {result.path} ({result.computed} computed,"
        f" {result.skipped} already there)"
    )
    if spec.plot is not None:
        from platoonlab.plot import save

        fig = result.plot(spec.plot.metric, spec.plot.x, spec.plot.y)
        (path,) = save(fig, result.figure_path(spec.plot.metric))
        print(f"figure: {path}")
    failed = int(result.frame["error"].notna().sum()) if "error" in result.frame else 0
    if failed:
        print(f"{failed} runs failed; see the 'error' column", file=sys.stderr)
    return 0
