"""Fault detection over Monte-Carlo runs of the paper's experiment with noise (issue 18).

For each fault kind of ``[[faults]]`` (stuck, dropout, bias, noise, spoof), ``--runs`` runs
of ``examples/paper_experiment.toml`` with sensor noise (LIDAR 5 cm, odometry 2 cm/s, IMU
2 cm/s^2) and the gap check on, each with one fault of that kind on a random follower at a
random onset (8-60 s) and size (bias and spoof: 0.5-3 m either sign; noise: 0.3-1.5 m std),
and its own seed; one batch per kind (:func:`platoonlab.sim.engine.run_batch`). Prints per
kind: detected / injected, the right source condemned, the detection delay (median, p95,
max) against the stated bound (:func:`platoonlab.step.gapcheck.detection_bound`, its
largest over the kind's runs), and the safe stops. Then ``--clean`` fault-free runs of
``--hours`` of vehicle time in all and their false alarms per hour.

Run: ``.venv/bin/python bench/bench_faults.py [--runs 50] [--clean 8] [--seed 0]``.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from platoonlab.config import FAULT_KINDS, Config, load_config  # noqa: E402
from platoonlab.sim.engine import run_batch  # noqa: E402
from platoonlab.step import faults, gapcheck  # noqa: E402

NOISE = {"sensors.gap_noise": 0.05, "sensors.speed_noise": 0.02, "sensors.accel_noise": 0.02}


def _size(kind: str, rng: np.random.Generator) -> float:
    if kind == "noise":
        return float(rng.uniform(0.3, 1.5))
    if kind in ("bias", "spoof"):
        return float(rng.uniform(0.5, 3.0) * rng.choice([-1.0, 1.0]))
    return 0.0


def one_kind(base: Config, kind: str, runs: int, rng: np.random.Generator) -> dict[str, Any]:
    cases = [
        (int(rng.integers(1, base.n)), float(rng.uniform(8.0, 60.0)), _size(kind, rng))
        for _ in range(runs)
    ]
    configs = [
        base.replace(
            {"faults": [{"kind": kind, "vehicle": i, "start": t0, "duration": 15.0, "size": s}]}
        )
        for i, t0, s in cases
    ]
    seeds = [int(rng.integers(1 << 31)) for _ in range(runs)]
    batch = run_batch(configs, seeds=seeds)
    assert batch.detections is not None
    delays, right, stops, bound = [], 0, 0, 0.0
    for (i, _t0, s), cfg, det in zip(cases, configs, batch.detections, strict=True):
        bound = max(bound, gapcheck.detection_bound(cfg, kind, s, cfg.delay, cfg.sim.dt))
        events = [e for e in gapcheck.detection_events(cfg, det) if e["vehicle"] == i]
        stops += any(e["condemned"] == "safe stop" for e in events)
        mine = [e for e in events if e["kind"] == kind]
        if mine:
            delays.append(mine[0]["delay"])
            right += mine[0]["condemned"] == faults.SOURCE_NAMES[faults.KINDS[kind].source]
    d = np.array(delays) if delays else np.array([math.nan])
    return {
        "kind": kind,
        "detected": len(delays),
        "runs": runs,
        "right": right,
        "median": float(np.median(d)),
        "p95": float(np.percentile(d, 95)),
        "max": float(d.max()),
        "bound": bound,
        "stops": stops,
    }


def false_alarms(base: Config, runs: int, duration: float, seed: int) -> tuple[int, float]:
    cfg = base.replace({"sim.duration": duration})
    batch = run_batch([cfg] * runs, seeds=[seed * 1000 + k for k in range(runs)])
    assert batch.detections is not None
    alarms = int(np.isfinite(batch.detections[:, 1:, [0, 2, 4]]).any(axis=2).sum())
    return alarms, runs * (cfg.n - 1) * duration / 3600.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50, help="runs per fault kind")
    ap.add_argument("--clean", type=int, default=8, help="fault-free runs")
    ap.add_argument("--duration", type=float, default=900.0, help="of a fault-free run [s]")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    base = load_config(ROOT / "examples" / "paper_experiment.toml").replace(
        NOISE | {"gap_check.enabled": True}
    )
    rng = np.random.default_rng(args.seed)
    start = time.perf_counter()
    print(f"{'kind':8} {'detected':>9} {'source ok':>9} {'median':>8} {'p95':>8} {'max':>8}"
          f" {'bound':>8} {'stops':>6}")  # fmt: skip
    for kind in FAULT_KINDS:
        r = one_kind(base, kind, args.runs, rng)
        print(
            f"{kind:8} {r['detected']:>4}/{r['runs']:<4} {r['right']:>9} {r['median']:8.3f}"
            f" {r['p95']:8.3f} {r['max']:8.3f} {r['bound']:8.3f} {r['stops']:>6}"
        )
    alarms, hours = false_alarms(base, args.clean, args.duration, args.seed)
    print(
        f"fault-free: {alarms} false alarm(s) in {hours:.1f} vehicle-hours"
        f" ({alarms / hours:.3f} per hour; Siegmund's interval of the residual test:"
        f" {gapcheck.false_alarm_interval(base) * base.sim.dt / 3600:.3g} h at 100 Hz)"
    )
    print(f"({time.perf_counter() - start:.0f} s)")


if __name__ == "__main__":
    main()
