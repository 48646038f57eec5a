"""``python -m platoonlab.warmup``: compile the simulation engine once, into Numba's disk cache.

``make install`` (and so ``make demo``) runs it right after installing, so that the first
``platoonlab simulate`` loads the engine instead of compiling it (see
:mod:`platoonlab.sim.jitcache`). Each kernel is compiled by running it, through
:func:`platoonlab.sim.engine.run_plan` like the commands do, on a tiny platoon: a kernel's
machine code depends on the types of its arguments only (the same for every config), not
on their values, so these runs leave exactly the entries that every later run looks up.

Kernels (``--kernels``; by default those of a single run, :data:`DEFAULT`):

``linear``
    the run-by-run kernel of the paper's linear law: ``simulate`` and ``compare`` of a
    ``kind = "linear"`` config;
``any``
    the run-by-run kernel for every other law (``acc``, ``ploeg``, a user's
    ``file.py:Class``, whose own law then compiles in a fraction of a second);
``stepped``
    the shared step pipeline (:func:`platoonlab.step.pipeline.control_step`) that a
    ``[[maneuvers]]`` run (:mod:`platoonlab.sim.stepped`) and ``--engine sumo`` call step by
    step from Python, for every law;
``lockstep``
    the lockstep batch kernel of ``sweep`` batches of the linear law (32 runs or more);
    the slowest to compile (1-3 min), so only on request
    (``make install WARMUP="linear any lockstep"``).

It also writes the package's byte code (an editable install does not), loads matplotlib
once, which builds its font cache on a fresh install, and compiles a vehicle process's
fusion step (:func:`platoonlab.runtime.fusion.kf_step`) and its control tick's stages
(:mod:`platoonlab.runtime.supervisor` over :mod:`platoonlab.step.pipeline`).
"""

from __future__ import annotations

import argparse
import io
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from platoonlab.config import Config, parse

_PLATOON = {
    "platoon": {"vehicles": 3, "topology": "mpf", "predecessors": 2},
    "vehicle": {"tau": 0.9},
    "spacing": {"headway": 0.78, "standstill": 0.6},
    "comms": {"delay": 0.05},
    "leader": {"segments": [{"kind": "step", "start": 0.0, "value": 0.1}]},
    "sim": {"duration": 0.1, "dt": 0.01},
}
"""A tiny platoon (the paper's spacing and delay, 10 steps): only the argument types count."""


def _config(controller: dict[str, object]) -> Config:
    return parse({**_PLATOON, "controller": controller})


def _run(config: Config, *, lockstep: bool) -> None:
    from platoonlab.sim.engine import run_plan
    from platoonlab.sim.plan import build

    structure, plan, _ = build([config])
    run_plan(structure, plan, keep=not lockstep, lockstep=lockstep)


def _linear() -> None:
    _run(_config({"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41}), lockstep=False)


def _any() -> None:
    _run(_config({"kind": "acc"}), lockstep=False)


def _lockstep() -> None:
    _run(_config({"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41}), lockstep=True)


def _stepped() -> None:
    from platoonlab.sim.stepped import simulate_maneuvers

    doc = {
        **_PLATOON,
        "controller": {"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41},
        "maneuvers": [{"kind": "leave", "vehicle": 1, "start": 0.05}],
    }
    simulate_maneuvers(parse(doc))


def _byte_code() -> None:
    import compileall

    import platoonlab

    compileall.compile_dir(Path(platoonlab.__file__).parent, quiet=1)


def _matplotlib() -> None:
    from matplotlib.figure import Figure

    fig = Figure()
    fig.add_subplot().set_title("warm-up")
    fig.savefig(io.BytesIO(), format="png")  # renders the text; no global backend switched


def _vehicle() -> None:
    from platoonlab.runtime.fusion import Estimate, warm_up
    from platoonlab.runtime.supervisor import Supervisor

    warm_up()
    config = _config({"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41})
    rest = Estimate(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
    for index in (0, 1):  # the leader's stage, a follower's view and law stages
        Supervisor(config, index).decide(0.0, rest, rest, 0.0, {}, running=True, dt=0.1)


@dataclass(frozen=True)
class Step:
    """One thing the warm-up prepares."""

    name: str
    what: str
    run: Callable[[], None]


STEPS: dict[str, Step] = {
    "linear": Step("linear", "kernel of the linear law (simulate)", _linear),
    "any": Step("any", "kernel for any other law (acc, ploeg, your own)", _any),
    "lockstep": Step("lockstep", "lockstep batch kernel (sweep)", _lockstep),
    "stepped": Step("stepped", "step pipeline of maneuver runs and --engine sumo", _stepped),
}

DEFAULT = ("linear", "any", "stepped")
"""What ``make install`` compiles: the kernels of ``simulate``, ``compare`` and ``launch``
and the step pipeline of maneuver runs."""


def warm(names: Sequence[str], report: Callable[[str], None] = print) -> dict[str, float]:
    """Prepare matplotlib and the kernels ``names`` (keys of :data:`STEPS`); return the
    seconds each took (a cached kernel loads in well under a second)."""
    from platoonlab.sim.jitcache import quiet

    took: dict[str, float] = {}
    steps = [
        Step("byte code", "byte code of the package", _byte_code),
        Step("matplotlib", "figures (matplotlib font cache)", _matplotlib),
        Step("vehicle", "a vehicle process's fusion and control stages (launch)", _vehicle),
    ]
    steps += [STEPS[name] for name in names]
    for step in steps:
        started = time.perf_counter()
        with quiet():
            step.run()
        took[step.name] = time.perf_counter() - started
        report(f"  {step.what}: {took[step.name]:.1f} s")
    return took


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m platoonlab.warmup",
        description="compile the simulation engine once into Numba's disk cache",
    )
    parser.add_argument(
        "--kernels",
        nargs="+",
        choices=tuple(STEPS),
        default=list(DEFAULT),
        help=f"kernels to compile (default: {' '.join(DEFAULT)})",
    )
    args = parser.parse_args(argv)
    print(
        f"compiling the simulation engine once ({len(args.kernels)} kernels, about 20-60 s"
        " each), cached afterwards",
        flush=True,
    )
    started = time.perf_counter()
    warm(args.kernels, report=lambda line: print(line, flush=True))
    elapsed = time.perf_counter() - started
    print(f"engine ready in {elapsed:.1f} s; later runs load it from the cache", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
