"""The lockstep kernel against the run-by-run linear kernel, to the last bit (issue 4: a
batch equals its runs simulated one by one)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from simcases import make

from platoonlab.config import Config
from platoonlab.errors import SimulationError
from platoonlab.sim import lockstep
from platoonlab.sim.engine import BatchResult, run_plan
from platoonlab.sim.plan import build

FIELDS = ("metrics", "samples", "collision_time", "collision_vehicle", "p", "v", "a", "u", "mode")


def variants(base: dict[str, Any], runs: int, delays: tuple[float, ...]) -> list[Config]:
    """``runs`` configs of ``base`` that differ in gains and τ within one block, and in
    their delay Δ [s] when ``delays`` has several (lanes then read the history at
    different slots; with one, a block reads one slot for all its lanes)."""
    out = []
    for r in range(runs):
        out.append(
            make(
                {
                    **base,
                    "sim.duration": 20.0,
                    "controller.kp": 0.1 + 0.01 * (r % 5),
                    "controller.kv": 0.61 + 0.02 * (r % 3),
                    "comms.delay": delays[r % len(delays)],
                    "vehicle.tau": 0.9 - 0.1 * (r % 4),
                    "comms.seed": r,
                }
            )
        )
    return out


def both(configs: list[Config]) -> tuple[BatchResult, BatchResult]:
    structure, plan, _ = build(configs)
    fast = run_plan(structure, plan, keep=True, lockstep=True)
    ref = run_plan(structure, plan, keep=True, lockstep=False)
    return fast, ref


def assert_same(fast: BatchResult, ref: BatchResult) -> None:
    for name in FIELDS:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


# The lockstep kernel's branches: losses, vehicle lengths, neighbours behind (bd) with
# prediction of stale data, sensor noise and bias, limits and no delayed own state.
CASES: dict[str, dict[str, Any]] = {
    "lossy_mpf": {"platoon.vehicles": 10, "comms.loss": 0.1, "vehicle.length": 4.3},
    "bd_predict": {
        "platoon.topology": "bd",
        "platoon.predecessors": None,
        "comms.stale": "predict",
        "comms.loss": 0.3,
    },
    "noise_limits": {
        "sensors.speed_noise": 0.05,
        "sensors.accel_noise": 0.02,
        "sensors.speed_bias": 0.1,
        "sensors.gap_noise": 0.1,
        "vehicle.accel_limits": [-0.15, 0.08],
        "lowlevel.jerk_limit": 0.5,
        "vehicle.max_speed": 0.6,
        "controller.delay_own_state": False,
    },
}


@pytest.mark.parametrize("delays", [(0.05,), (0.05, 0.03, 0.1)], ids=["one_delay", "delays"])
@pytest.mark.parametrize("name", sorted(CASES))
def test_lockstep_equals_the_run_by_run_kernel_to_the_last_bit(
    name: str, delays: tuple[float, ...]
) -> None:
    # 70 runs: one full block and a partial one
    fast, ref = both(variants(CASES[name], lockstep.BLOCK + 6, delays))
    assert_same(fast, ref)
    assert ref.p is not None
    assert np.ptp(ref.p[:, -1, -1]) > 0.0  # the runs really differ


def test_a_collision_stops_its_run_and_not_the_others_of_its_block() -> None:
    # Leader braking at -3 m/s^2 from 10 m/s: followers 2 m apart cannot stop in time
    # (as in test_sim_engine's crafted collision); the others, 40 m apart, can.
    configs = []
    for r in range(20):
        spacing = 2.0 if r % 3 == 0 else 40.0
        upd = {
            "sim.initial": {"speeds": [10.0] * 4, "positions": [-spacing * m for m in range(4)]},
            "sim.duration": 20.0,
            "comms.loss": 0.2,
            "comms.seed": r,
            "controller.ka": 0.41 + 0.01 * r,
        }
        seg = [{"kind": "brake-to-stop", "start": 1.0 + 0.1 * r, "value": -3.0}]
        configs.append(make(upd, segments=seg))
    fast, ref = both(configs)
    assert_same(fast, ref)
    stopped = ref.samples < ref.samples.max()
    assert stopped.any()
    assert not stopped.all()
    assert np.isnan(ref.collision_time[~stopped]).all()


def test_other_batches_are_not_its_case() -> None:
    others: dict[str, dict[str, Any]] = {
        "beacons": {"comms.rate": 10.0},
        "gilbert_elliott": {
            "comms.loss_model": "gilbert-elliott",
            "comms.gilbert_elliott": {"p_gb": 0.05, "p_bg": 0.3},
        },
        "two_rate": {"controller.rate": 10.0},
        "timeout": {"comms.timeout": 0.2},
    }
    for name, upd in others.items():
        structure, plan, _ = build([make({**upd, "sim.duration": 1.0})] * 2)
        assert not lockstep.fits(structure.law, plan), name
        with pytest.raises(SimulationError, match="lockstep"):
            run_plan(structure, plan, keep=False, lockstep=True)
    structure, plan, _ = build([make({"sim.duration": 1.0})])
    assert lockstep.fits(structure.law, plan)
