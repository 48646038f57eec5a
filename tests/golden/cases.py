"""Golden trajectories: what the engines produced before the step pipeline was shared.

Issue 14 moved the per-step logic of the native kernel, the SUMO co-simulation and the
runtime into shared compiled stages, with "no behaviour change" as its constraint. These
cases were recorded before that change (at commit 8b9e7cd) and are asserted bit for bit
after it (tests/golden/test_goldens.py). Re-record them only for an intended behaviour
change, and say so in the commit:

    .venv/bin/python tests/golden/cases.py --record [NAME ...]

Each case covers a different path through the step: the paper's platoon (the linear
kernel, every-step control, brake to stop), the experimental platform's config (two-rate
control, beacons with jitter and Bernoulli loss, sensor noise, fallback on timeout), a
Gilbert-Elliott lossy platoon with the custom controller (the generic kernel, predicted
stale data, own-state delay off, a fallback), and the SUMO co-simulation of the paper's
platoon.
"""

from __future__ import annotations

import argparse
import importlib.metadata
import sys
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab.config import Config, parse, set_path

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
HERE = Path(__file__).resolve().parent
FIELDS = ("t", "p", "v", "a", "u", "mode")


def _load(name: str, updates: dict[str, Any] | None = None) -> Config:
    path = EXAMPLES / name
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    for key, value in (updates or {}).items():
        set_path(data, key, value)
    return parse(data, source=path)


def paper() -> Config:
    return _load("paper_tpf.toml")


def platform() -> Config:
    return _load("paper_tpf_platform.toml")


def lossy_ge() -> Config:
    return _load(
        "custom_controller.toml",
        {
            "controller.rate": 10.0,
            "controller.delay_own_state": False,
            "comms.rate": 10.0,
            "comms.loss_model": "gilbert-elliott",
            "comms.gilbert_elliott": {
                "p_gb": 0.05, "p_bg": 0.3, "loss_good": 0.01, "loss_bad": 0.7,
            },
            "comms.jitter": {"dist": "uniform", "max": 0.02},
            "comms.links": [
                {"from": 1, "to": 2, "delay": 0.08, "loss_model": "bernoulli", "loss": 0.2}
            ],
            "comms.stale": "predict",
            "comms.timeout": 0.35,
            "comms.seed": 7,
            "sensors.gap_noise": 0.02,
            "sim.duration": 45.0,
        },
    )  # fmt: skip


def sumo_paper() -> Config:
    return _load("paper_tpf.toml", {"sim.engine": "sumo", "sim.duration": 30.0})


CASES: dict[str, Callable[[], Config]] = {
    "paper": paper,
    "platform": platform,
    "lossy_ge": lossy_ge,
    "sumo_paper": sumo_paper,
}


def run(name: str) -> dict[str, np.ndarray]:
    """The trajectories of case ``name`` as the engine of its config produces them now."""
    config = CASES[name]()
    if config.sim.engine == "sumo":
        from platoonlab.sumo import simulate as simulate_sumo  # the optional extra

        result = simulate_sumo(config)
        extra = {"sumo_version": np.array(sumo_version())}
    else:
        from platoonlab.sim import simulate

        result = simulate(config)
        extra = {}
    return {f: np.asarray(getattr(result, f)) for f in FIELDS} | extra


def sumo_version() -> str:
    """The installed SUMO release (a golden holds only for the release it was recorded with)."""
    return importlib.metadata.version("libsumo")


def path(name: str) -> Path:
    return HERE / f"{name}.npz"


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", action="store_true", help="write the .npz files")
    parser.add_argument("names", nargs="*", default=list(CASES))
    args = parser.parse_args(argv)
    for name in args.names:
        arrays = run(name)
        if args.record:
            np.savez_compressed(path(name), **arrays)
            print(f"recorded {path(name).relative_to(ROOT)} ({path(name).stat().st_size} bytes)")
        else:
            print(name, {k: v.shape for k, v in arrays.items()})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
