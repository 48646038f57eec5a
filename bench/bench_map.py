"""Stability-map speed: exact gain sets per second, vectorised, against point-wise analysis.

Prints, measured in this run (CPU time of this process, best of 3):

* the closed-form map of the paper's platoon over kp x kv (101 x 101 = 10,201 exact gain
  sets: internal stability, delay margin and ||H_l||∞ for l = 1, 2, plus Theorem 1/2's
  region) in gain sets per second (target: >= 2,000);
* the peer: one gain set at a time through ``platoonlab.analyze`` on a sample of the grid
  (the same exact per-vehicle answers, plus the whole-platoon interconnection, which the
  closed-form map does not need), and the ratio.

Run: ``.venv/bin/python bench/bench_map.py``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from platoonlab import analyze, load_config
from platoonlab.analysis.maps import parse_axis, stability_map

PAPER = Path(__file__).resolve().parents[1] / "examples" / "paper_tpf.toml"


def best(fn: Callable[[], object], repeats: int = 3) -> float:
    out = math.inf
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        out = min(out, time.process_time() - t0)
    return out


def main() -> None:
    config = load_config(PAPER)
    x = parse_axis("controller.kp=0.01:0.5:101")
    y = parse_axis("controller.kv=0:2:101", "--y")
    stability_map(config, x, y)  # warm-up (imports, caches)
    t_map = best(lambda: stability_map(config, x, y))
    n_map = x.values.size * y.values.size
    rng = np.random.default_rng(0)
    sample = [(float(rng.choice(x.values)), float(rng.choice(y.values))) for _ in range(40)]

    def pointwise() -> None:
        for kp, kv in sample:
            analyze(config.replace({"controller.kp": kp, "controller.kv": kv}))

    t_pt = best(pointwise, repeats=1)
    rate_map = n_map / t_map
    rate_pt = len(sample) / t_pt
    print(f"map, closed form, vectorised : {rate_map:10.0f} gain sets/s ({n_map} in {t_map:.2f} s)")
    print(f"analyze, one set at a time   : {rate_pt:10.1f} gain sets/s ({len(sample)} sets)")
    print(
        f"ratio map / point-wise       : {rate_map / rate_pt:10.0f} x   (target: >= 2,000 sets/s)"
    )


if __name__ == "__main__":
    main()
