"""First-run wait: the first ``platoonlab simulate`` of a fresh install against the second.

Copies the package sources into a temporary folder (no ``__pycache__``: no byte code and no
Numba cache, as after a fresh ``pip install``) and times, as subprocesses, in one run:

* without the warm-up: the first and the second ``platoonlab simulate CONFIG``;
* with the warm-up (a second fresh copy): ``python -m platoonlab.warmup`` as ``make install``
  runs it, then the first and the second ``simulate``.

Prints wall and CPU times and the ratios first / second for both (target with the
warm-up: <= 3). Wall time is what a user waits; on a machine shared with other jobs it
varies from run to run, the CPU time (user + system of the subprocess) much less.
Run: ``.venv/bin/python bench/bench_firstrun.py [CONFIG ...]`` (default: the paper's
``examples/paper_tpf.toml``; ``examples/custom_controller.toml`` exercises the kernel for
a user's law).
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_tpf.toml"


def fresh_copy(into: Path) -> Path:
    """A copy of ``src/platoonlab`` and ``examples`` under ``into`` without caches; returns
    the folder to put on ``PYTHONPATH``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.nbi", "*.nbc")
    shutil.copytree(ROOT / "src" / "platoonlab", into / "src" / "platoonlab", ignore=ignore)
    shutil.copytree(ROOT / "examples", into / "examples", ignore=ignore)
    return into / "src"


@dataclass(frozen=True)
class Timing:
    """How long a subprocess took: wall time [s] and its CPU time (user + system) [s]."""

    wall: float
    cpu: float


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def timed(cmd: list[str], src: Path, cwd: Path, *, echo: bool = False) -> Timing:
    """Times of ``cmd`` with ``src`` first on ``PYTHONPATH``; raises if it fails.
    ``echo``: print its stdout, indented."""
    env = {**os.environ, "PYTHONPATH": str(src), "MPLBACKEND": "Agg"}
    cpu0 = _children_cpu()
    started = time.perf_counter()
    done = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    elapsed = Timing(time.perf_counter() - started, _children_cpu() - cpu0)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({done.returncode}):\n{done.stderr}")
    if echo:
        for line in done.stdout.splitlines():
            print(f"    | {line}")
    return elapsed


def first_and_second(config: Path, *, warm: bool) -> tuple[Timing | None, Timing, Timing]:
    """(warm-up, first, second) times on a fresh copy (warm-up None if not run)."""
    with tempfile.TemporaryDirectory(prefix="platoonlab-firstrun-") as tmp:
        root = Path(tmp)
        src = fresh_copy(root)
        cfg = root / "examples" / config.name
        py = sys.executable
        t_warm = timed([py, "-m", "platoonlab.warmup"], src, root, echo=True) if warm else None
        runs = []
        for k in (1, 2):
            cmd = [py, "-m", "platoonlab", "simulate", str(cfg), "-o", str(root / f"out{k}")]
            runs.append(timed(cmd, src, root))
        return t_warm, runs[0], runs[1]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("configs", nargs="*", type=Path, default=[PAPER])
    args = parser.parse_args()
    print("wall time [s] (CPU time [s]) of each command; ratios of wall and of CPU time")
    print(f"{'config':<24} {'warm-up':>16} {'1st':>16} {'2nd':>16} {'1st/2nd':>8} {'(CPU)':>7}")

    def cell(t: Timing | None) -> str:
        return "-" if t is None else f"{t.wall:.1f} ({t.cpu:.1f})"

    for config in args.configs:
        for warm in (False, True):
            t_warm, first, second = first_and_second(config.resolve(), warm=warm)
            print(
                f"{config.name:<24} {cell(t_warm):>16} {cell(first):>16} {cell(second):>16}"
                f" {first.wall / second.wall:>8.2f} {first.cpu / second.cpu:>7.2f}",
                flush=True,
            )
    print("target: 1st/2nd <= 3 after the warm-up of make install ('-': no warm-up)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
