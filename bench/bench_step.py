"""The engine after issue 14 against the commit before it: same runs, both trees, one run.

Issue 14 shared the step stages between the native kernel, the SUMO co-simulation and the
runtime, with "figures stay within 5 %" as its constraint. This starts one worker process
for this tree and one for the tree of commit ``--baseline`` (``git archive`` into a
temporary folder, its own Numba cache); each builds the same batches and compiles once.
Then, ``--repeat`` times, it asks both for the same run one after the other (in alternating
order) and reads its CPU time:

* ``linear``: 50 runs x 10 vehicles x 60 s (dt = 0.01, Δ = 0.05 s, Bernoulli loss 0.1)
  through the linear law's run-by-run kernel;
* ``generic``: the same batch through the generic kernel (law as a first-class function);
* ``platform``: 20 runs of ``examples/paper_tpf_platform.toml`` (two-rate control, beacons
  with jitter and loss, sensor noise): the beacon and tick paths;
* ``sumo``: one SUMO co-simulation of the paper's platoon (20 s), when SUMO is installed.

On a shared machine the speed drifts by 2x within minutes, so the figure is the median of
the paired ratios this/baseline (each pair measured seconds apart), with both trees' best
and median times beside it. Below 1: this tree is faster.
Run: ``.venv/bin/python bench/bench_step.py --baseline 8b9e7cd [--repeat 12]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_runtime import baseline_tree

ROOT = Path(__file__).resolve().parents[1]

WORKER = r"""
import importlib.util, sys, time
from pathlib import Path
from platoonlab import load_config
from platoonlab.sim.engine import run_plan
from platoonlab.sim.plan import build

root = Path(sys.argv[1])
paper = load_config(root / "examples" / "paper_tpf.toml")
batch = paper.replace({"platoon.vehicles": 10, "comms.loss": 0.1, "sim.stop_on_collision": False})
st, plan, _ = build([batch] * 50, seeds=list(range(50)))
plat = load_config(root / "examples" / "paper_tpf_platform.toml")
pst, pplan, _ = build([plat] * 20, seeds=list(range(20)))
jobs = {
    "linear": lambda: run_plan(st, plan, keep=False, lockstep=False),
    "generic": lambda: run_plan(st, plan, keep=False, lockstep=False, specialise=False),
    "platform": lambda: run_plan(pst, pplan, keep=False, lockstep=False),
}
if all(importlib.util.find_spec(m) is not None for m in ("libsumo", "sumo")):
    from platoonlab.sumo import simulate
    cfg = paper.replace({"sim.engine": "sumo", "sim.duration": 20.0})
    jobs["sumo"] = lambda: simulate(cfg)
for job in jobs.values():
    job()  # compile or load
print(" ".join(jobs), flush=True)
for line in sys.stdin:
    t0 = time.process_time()
    jobs[line.strip()]()
    print(time.process_time() - t0, flush=True)
"""


def worker(src: Path) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    return subprocess.Popen(
        [sys.executable, "-c", WORKER, str(ROOT)], env=env, text=True,
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
    )  # fmt: skip


def ask(proc: subprocess.Popen[str], job: str) -> float:
    assert proc.stdin is not None
    assert proc.stdout is not None
    proc.stdin.write(job + "\n")
    proc.stdin.flush()
    line = proc.stdout.readline()
    if not line:
        raise SystemExit(f"a worker died during {job!r}")
    return float(line)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="REV", required=True, help="the commit to compare")
    parser.add_argument("--repeat", type=int, default=12, help="pairs per figure")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-step-") as tmp:
        trees = {"this": ROOT / "src", "baseline": baseline_tree(args.baseline, Path(tmp))}
        procs = {name: worker(src) for name, src in trees.items()}
        try:
            jobs = None
            for proc in procs.values():  # compiled and ready (the first line: its jobs)
                assert proc.stdout is not None
                ready = proc.stdout.readline().split()
                if not ready:
                    raise SystemExit("a worker failed to start")
                jobs = ready if jobs is None else [j for j in jobs if j in ready]
            assert jobs is not None
            times: dict[tuple[str, str], list[float]] = {}
            for k in range(args.repeat):
                for job in jobs:
                    order = ("this", "baseline") if k % 2 == 0 else ("baseline", "this")
                    for name in order:
                        times.setdefault((name, job), []).append(ask(procs[name], job))
                print(f"pair {k + 1}/{args.repeat} done", flush=True)
        finally:
            for proc in procs.values():
                if proc.stdin is not None:
                    proc.stdin.close()
                proc.wait(timeout=60)
        for job in jobs:
            new, old = times[("this", job)], times[("baseline", job)]
            ratio = statistics.median(b / a for a, b in zip(old, new, strict=True))
            print(f"{job:>9}: this best {min(new):.3f} s, median {statistics.median(new):.3f} s;"
                  f" baseline {args.baseline} best {min(old):.3f} s, median"
                  f" {statistics.median(old):.3f} s; median paired ratio this/baseline"
                  f" {ratio:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
