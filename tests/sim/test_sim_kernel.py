"""The linear law's own kernel against the generic one (law as a first-class function)."""

from __future__ import annotations

import numpy as np
import pytest
from simcases import make

from platoonlab.control.linear import linear_law
from platoonlab.sim import kernel
from platoonlab.sim.engine import run_plan
from platoonlab.sim.plan import build

# Every branch of the time loop the linear law meets: delayed own states, Bernoulli and
# Gilbert–Elliott loss, beacons with jitter, timeout fallback, prediction, noise, neighbours
# ahead and behind (bd), two-rate control with limits, vehicle lengths.
CASES = {
    "lossy_mpf": {"platoon.vehicles": 10, "comms.loss": 0.1, "vehicle.length": 4.3},
    "noise_fallback": {
        "comms.loss": 0.6,
        "comms.timeout": 0.1,
        "sensors.speed_noise": 0.05,
        "sensors.gap_noise": 0.1,
        "sensors.gap_bias": 0.2,
    },
    "bd_predict": {
        "platoon.topology": "bd",
        "platoon.predecessors": None,
        "comms.stale": "predict",
        "comms.loss": 0.3,
        "controller.kp": 0.2,
    },
    "beacons_ge": {
        "comms.rate": 10.0,
        "comms.timeout": 0.35,
        "comms.jitter": {"dist": "exponential", "mean": 0.02},
        "comms.loss_model": "gilbert-elliott",
        "comms.gilbert_elliott": {"p_gb": 0.05, "p_bg": 0.3},
    },
    "two_rate": {
        "controller.rate": 10.0,
        "lowlevel.rate": 50.0,
        "lowlevel.jerk_limit": 2.0,
        "vehicle.accel_limits": [-3.0, 2.0],
        "controller.delay_own_state": False,
    },
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_linear_kernel_equals_the_generic_kernel_to_the_last_bit(name: str) -> None:
    cfg = make({"sim.stop_on_collision": False, **CASES[name]})
    st, plan, _ = build([cfg] * 3, seeds=[1, 2, 3])
    assert st.law is linear_law
    assert kernel.SPECIALISED[linear_law] is kernel.run_kernel_linear
    fast = run_plan(st, plan, keep=True)
    generic = run_plan(st, plan, keep=True, specialise=False)
    assert fast.p is not None
    assert generic.p is not None
    assert np.isfinite(fast.p).all()
    for field in ("metrics", "samples", "collision_time", "p", "v", "a", "u", "mode"):
        np.testing.assert_array_equal(getattr(fast, field), getattr(generic, field))


def test_the_cases_reach_the_fallback_and_lose_packets() -> None:
    """The cases above do exercise the fallback branch (else the comparison proves less)."""
    cfg = make({"sim.stop_on_collision": False, **CASES["noise_fallback"]})
    st, plan, _ = build([cfg], seeds=[1])
    assert run_plan(st, plan, keep=False).metric("fallback_episodes")[0, 1:].sum() > 0
