"""The shared step pipeline against the commit before it: same runs, both trees, one run.

Issue 14 moved steps 1-4 of the native kernel and of the SUMO co-simulation into the
compiled stages of :mod:`platoonlab.step` with "figures stay within 5 %" as its
constraint. This measures, in fresh processes for this tree and for the tree of commit
``--baseline`` (``git archive`` into a temporary folder, its own Numba cache), alternately
and ``--repeat`` times each, the best CPU time of:

* ``linear``: a batch of 200 runs x 10 vehicles x 60 s (dt = 0.01, Δ = 0.05 s, Bernoulli
  loss 0.1) through the linear law's run-by-run kernel;
* ``generic``: the same batch through the generic kernel (law as a first-class function);
* ``platform``: 50 runs of ``examples/paper_tpf_platform.toml`` (two-rate control,
  beacons with jitter and loss, sensor noise): the beacon and tick paths;
* ``sumo``: one SUMO co-simulation of the paper's platoon (30 s), when SUMO is installed.

and prints each figure with the ratio this/baseline (below 1: the new tree is faster).
Run: ``.venv/bin/python bench/bench_step.py --baseline 8b9e7cd [--repeat 3]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from bench_runtime import baseline_tree

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import importlib.util, json, math, sys, time
from pathlib import Path
from platoonlab import load_config
from platoonlab.config import set_path
from platoonlab.sim.engine import run_plan
from platoonlab.sim.plan import build

root = Path(sys.argv[1])
def best(fn, repeats=3):
    out = math.inf
    for _ in range(repeats):
        t0 = time.process_time(); fn(); out = min(out, time.process_time() - t0)
    return out

paper = load_config(root / "examples" / "paper_tpf.toml")
batch = paper.replace({"platoon.vehicles": 10, "comms.loss": 0.1, "sim.stop_on_collision": False})
st, plan, _ = build([batch] * 200, seeds=list(range(200)))
plat = load_config(root / "examples" / "paper_tpf_platform.toml")
pst, pplan, _ = build([plat] * 50, seeds=list(range(50)))
fig = {}
for name, fn in {
    "linear": lambda: run_plan(st, plan, keep=False, lockstep=False),
    "generic": lambda: run_plan(st, plan, keep=False, lockstep=False, specialise=False),
    "platform": lambda: run_plan(pst, pplan, keep=False, lockstep=False),
}.items():
    fn()  # compile or load
    fig[name] = best(fn)
if all(importlib.util.find_spec(m) is not None for m in ("libsumo", "sumo")):
    from platoonlab.sumo import simulate
    cfg = paper.replace({"sim.engine": "sumo", "sim.duration": 30.0})
    simulate(cfg)
    fig["sumo"] = best(lambda: simulate(cfg), 2)
print(json.dumps(fig))
"""


def probe(src: Path) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(src)}
    proc = subprocess.run(
        [sys.executable, "-c", PROBE, str(ROOT)], env=env, capture_output=True, text=True,
        check=False,
    )  # fmt: skip
    if proc.returncode != 0:
        raise SystemExit(f"probe of {src} failed: {proc.stderr.strip().splitlines()[-1:]}")
    out: dict[str, float] = json.loads(proc.stdout.strip().splitlines()[-1])
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="REV", required=True, help="the commit to compare")
    parser.add_argument("--repeat", type=int, default=3, help="rounds per tree")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="platoonlab-bench-step-") as tmp:
        trees = {"this": ROOT / "src", "baseline": baseline_tree(args.baseline, Path(tmp))}
        runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
        for k in range(args.repeat):
            for name, src in trees.items():  # alternately: the same machine state
                runs[name].append(probe(src))
                print(f"round {k + 1}/{args.repeat} {name}: {runs[name][-1]}", flush=True)
        for fig in runs["this"][0]:
            new = statistics.median(r[fig] for r in runs["this"])
            old = statistics.median(r[fig] for r in runs["baseline"])
            print(f"{fig:>9}: this {new:.3f} s, baseline {args.baseline} {old:.3f} s,"
                  f" ratio this/baseline {new / old:.3f}")  # fmt: skip


if __name__ == "__main__":
    main()
