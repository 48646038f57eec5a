"""Simulation speed: the paper's single run and a batch, against a plain Python loop.

Prints (all measured in this run; one-core figures are CPU time of one process, best of
several repeats; two-core figures are wall time):

* the single-run time of ``examples/paper_tpf.toml`` (4 vehicles, 60 s, dt = 0.01) through
  ``platoonlab.simulate`` after compilation (target: < 50 ms), and its ratio against a plain
  per-vehicle Python loop of the same model (exact ZOH lag, exactly Δ-delayed states);
* the batch of issue 4 (1,000 runs x 10 vehicles x 60 s, dt = 0.01, linear law,
  Δ = 0.05 s, Bernoulli loss 0.1): time and vehicle-steps per second on one core, with the
  lockstep kernel (blocks of runs at once, what the engine picks for this batch), the linear
  law's own run-by-run kernel and the generic kernel (law as a first-class function), and
  their ratios against the Python loop and against the run-by-run linear kernel; then the
  same batch split in two halves over two worker processes (wall time, workers started and
  their kernels loaded beforehand);
* peak memory of 10,000 runs x 10 vehicles x 60 s with metrics only, in one process and
  one plan (tracemalloc peak of the Python and NumPy allocations, and the process's peak
  resident set size).

Run: ``.venv/bin/python bench/bench_sim.py [--runs 1000] [--memory-runs 10000]``.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import resource
import time
import tracemalloc
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from platoonlab import load_config, simulate
from platoonlab.config import Config
from platoonlab.sim import kernel, lockstep
from platoonlab.sim.engine import run_plan
from platoonlab.sim.plan import build

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_tpf.toml"


def best_time(fn: Callable[[], object], repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    return best


def python_loop(config: Config) -> int:
    """The paper's model in plain Python, vehicle by vehicle: the peer of the engine.

    Same physics as the engine's default path: exact ZOH step of tau a' + a = u, linear
    MPF law (eq. control_input_with_uniform_delay) on states delayed by Δ, obtained from
    the stored history with the exact lag solution. Returns the vehicle-steps done.
    """
    n, dt = config.n, config.sim.dt
    steps = round(config.sim.duration / dt)
    delay = config.delay
    tau = [v.tau for v in config.vehicles]
    h = [v.headway for v in config.vehicles]
    d = [v.standstill for v in config.vehicles]
    gains = [(v.gains.kp, v.gains.kv, v.gains.ka) for v in config.vehicles]  # type: ignore[attr-defined]
    nbrs = config.topology.neighbors
    q = math.ceil(delay / dt - 1e-9)
    s = q * dt - delay

    def coeffs(t: float, span: float) -> tuple[float, ...]:
        one_e = -math.expm1(-span / t)
        tail = t * span - t * t * one_e
        return (1 - one_e, one_e, t * one_e, span - t * one_e, span, tail, span * span / 2 - tail)

    step_c = [coeffs(t, dt) for t in tau]
    frac_c = [coeffs(t, s) for t in tau]
    p = [-i * d[i] for i in range(n)]
    v = [0.0] * n
    a = [0.0] * n
    hist: list[list[tuple[float, float, float, float]]] = []
    u0 = [0.1 if k * dt >= 5.0 else 0.0 for k in range(steps + 1)]
    for k in range(steps):
        row = [(p[i], v[i], a[i], 0.0) for i in range(n)]
        hist.append(row)
        u = [u0[k]] + [0.0] * (n - 1)
        for i in range(1, n):
            delayed = []
            for j in (i, *nbrs[i]):
                if k - q < 0:
                    delayed.append((p[j] - v[j] * delay, v[j], 0.0))
                    continue
                hp, hv, ha, hu = hist[k - q][j]
                c = frac_c[j]
                delayed.append(
                    (
                        hp + c[4] * hv + c[5] * ha + c[6] * hu,
                        hv + c[2] * ha + c[3] * hu,
                        c[0] * ha + c[1] * hu,
                    )
                )
            pi, vi, ai = delayed[0]
            kp, kv, ka = gains[i]
            total = 0.0
            for (pj, vj, aj), j in zip(delayed[1:], nbrs[i], strict=True):
                desired = sum(h[m] * vi + d[m] for m in range(j + 1, i + 1))
                total += kp * (pi - pj + desired) + kv * (vi - vj) + ka * (ai - aj)
            u[i] = -total
        for i in range(n):
            c = step_c[i]
            hist[k][i] = (p[i], v[i], a[i], u[i])
            p[i], v[i], a[i] = (
                p[i] + c[4] * v[i] + c[5] * a[i] + c[6] * u[i],
                v[i] + c[2] * a[i] + c[3] * u[i],
                c[0] * a[i] + c[1] * u[i],
            )
    return n * steps


def batch_config() -> Config:
    """Issue 4's batch platoon: the paper's MPF (r = 2) with 10 vehicles, Δ = 0.05 s, loss 0.1."""
    return load_config(PAPER).replace(
        {"platoon.vehicles": 10, "comms.loss": 0.1, "sim.stop_on_collision": False}
    )


def run_seeds(seeds: range) -> tuple[float, float]:
    """Worker task: build and run the batch for ``seeds``; (build, run) wall times [s]."""
    cfg = batch_config()
    t0 = time.perf_counter()
    structure, plan, _ = build([cfg] * len(seeds), seeds=list(seeds))
    t1 = time.perf_counter()
    run_plan(structure, plan, keep=False)
    return t1 - t0, time.perf_counter() - t1


def kernel_compiles(fn: object = kernel.run_kernel_linear) -> tuple[int, int]:
    """(loads from the disk cache, compilations) of kernel ``fn`` in this process."""
    stats = getattr(fn, "stats")  # noqa: B009
    return sum(stats.cache_hits.values()), sum(stats.cache_misses.values())


def first_run() -> tuple[float, int, int]:
    """Worker task: a fresh process's first batch run [s] (a batch just big enough for the
    lockstep kernel) and that kernel's loads, compiles."""
    t0 = time.perf_counter()
    run_seeds(range(lockstep.MIN_RUNS))
    return (time.perf_counter() - t0, *kernel_compiles(lockstep.run_lockstep))


def two_cores(runs: int) -> tuple[float, float, list[tuple[float, int, int]]]:
    """Wall time [s] of ``runs`` split in two halves over two processes, the slower half's
    build time [s], and each fresh worker's (first run [s], kernel loads, compiles); the
    workers are started and warmed (kernel loaded) before the timed batch."""
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        firsts = [pool.submit(first_run) for _ in range(2)]
        warm = [f.result() for f in firsts]
        half = runs // 2
        t0 = time.perf_counter()
        parts = list(pool.map(run_seeds, [range(half), range(half, runs)]))
        wall = time.perf_counter() - t0
    return wall, max(b for b, _ in parts), warm


def peak_memory(runs: int) -> tuple[float, float, float]:
    """(tracemalloc peak [B], peak RSS of this process [B], wall time [s]) of one batch of
    ``runs`` runs with metrics only."""
    cfg = batch_config()
    tracemalloc.start()
    t0 = time.perf_counter()
    structure, plan, _ = build([cfg] * runs, seeds=list(range(runs)))
    res = run_plan(structure, plan, keep=False)
    wall = time.perf_counter() - t0
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    if not np.isfinite(res.metrics[:, 1:]).all():  # the leader has no gap (min_gap inf)
        raise RuntimeError("the memory batch produced non-finite metrics")
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0  # Linux: KiB
    return float(peak), rss, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000, help="runs in the batch")
    parser.add_argument(
        "--memory-runs", type=int, default=10_000, help="runs of the peak-memory batch"
    )
    args = parser.parse_args()

    paper = load_config(PAPER)
    t0 = time.perf_counter()
    simulate(paper)
    loads, compiles = kernel_compiles()
    print(
        f"first call: {time.perf_counter() - t0:.2f} s (linear kernel: {loads} loaded from the"
        f" disk cache, {compiles} compiled)"
    )

    single = best_time(lambda: simulate(paper), repeats=20)
    peer_cfg = paper.replace({"leader.segments": [{"kind": "step", "start": 5.0, "value": 0.1}]})
    vs_peer = python_loop(peer_cfg)
    peer = best_time(lambda: python_loop(peer_cfg), repeats=2)
    peer_rate = vs_peer / peer
    print(
        f"single run, paper config (4 vehicles, 60 s, dt 0.01): {single * 1e3:.1f} ms"
        f" (target < 50 ms)"
    )
    print(
        f"  plain Python loop of the same model: {peer * 1e3:.0f} ms"
        f"  -> engine is {peer / single:.0f}x faster"
    )

    cfg = batch_config()
    structure, plan, _ = build([cfg] * args.runs, seeds=list(range(args.runs)))
    vsteps = args.runs * cfg.n * (plan.n_steps + 1)
    print(
        f"batch: {args.runs} runs x {cfg.n} vehicles x {cfg.sim.duration:g} s,"
        f" dt {cfg.sim.dt:g}, linear, delay {cfg.delay:g} s, loss 0.1"
        f" ({vsteps:.3g} vehicle-steps)"
    )
    kernels = (
        ("lockstep kernel", True, True),
        ("linear kernel, run by run", True, False),
        ("generic kernel, run by run", False, False),
    )
    rates = {}
    for label, specialise, lock in kernels:
        run_plan(structure, plan, keep=False, specialise=specialise, lockstep=lock)
        batch = best_time(
            lambda s=specialise, ls=lock: run_plan(
                structure, plan, keep=False, specialise=s, lockstep=ls
            ),
            repeats=3,
        )
        rates[label] = rate = vsteps / batch
        print(
            f"  one core, {label}: {batch:.2f} s = {rate:.3g} vehicle-steps/s/core"
            f" (issue 4 target 5e7) = {rate / peer_rate:.0f}x the Python loop"
            f" ({peer_rate:.3g} vehicle-steps/s)"
        )
    loads, compiles = kernel_compiles(lockstep.run_lockstep)
    print(
        f"  lockstep / run-by-run linear kernel:"
        f" {rates['lockstep kernel'] / rates['linear kernel, run by run']:.2f}x"
        f" (lockstep kernel: {loads} loaded from the disk cache, {compiles} compiled)"
    )
    wall, build_s, warm = two_cores(args.runs)
    for w, (first, loads, compiles) in enumerate(warm):
        print(
            f"  fresh worker {w}: first run {first:.2f} s, lockstep kernel {loads} loaded"
            f" from the disk cache, {compiles} compiled"
        )
    print(
        f"  two cores (two processes, {args.runs // 2} runs each): {wall:.2f} s wall"
        f" (of which building a half's plan {build_s:.2f} s; issue 4 target < 5 s)"
        f" = {vsteps / wall:.3g} vehicle-steps/s"
    )

    peak, rss, wall = peak_memory(args.memory_runs)
    print(
        f"memory: {args.memory_runs} runs x {cfg.n} vehicles x {cfg.sim.duration:g} s,"
        f" metrics only, one process, one plan: tracemalloc peak {peak / 2**20:.1f} MiB,"
        f" peak RSS {rss / 2**20:.0f} MiB (issue 4 target < 2 GB); {wall:.1f} s"
    )


if __name__ == "__main__":
    main()
