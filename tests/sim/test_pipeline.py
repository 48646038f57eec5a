"""The shared step pipeline (what SUMO and the runtime run) against the native kernel.

The kernel writes steps 1-4 out for speed (see :mod:`platoonlab.sim.kernel`); here the
pipeline's compiled :func:`~platoonlab.step.pipeline.control_step`, driven step by step from
Python with the kernel's own plant (the exact ZOH step of
:func:`platoonlab.model.limits.advance_c`), must give the kernel's trajectories and modes to
the last bit on random configs: every branch (beacons with jitter, Bernoulli and
Gilbert-Elliott loss, timeouts and the fallback, predict, own-state delay on or off,
two-rate control with limits, noise, lengths, topologies, the safety supervisor,
injected faults and the gap check).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from simcases import make

from platoonlab.model.limits import advance_c
from platoonlab.sim.engine import run_plan
from platoonlab.sim.plan import build
from platoonlab.step import gapcheck
from platoonlab.step.laws import LawAddress
from platoonlab.step.pipeline import compiled_step, fresh_state
from platoonlab.step.stages import mode_code

TOPOLOGIES = [("pf", None), ("bd", None), ("mpf", 2), ("tplf", None)]


def random_case(rng: np.random.Generator) -> dict[str, Any]:
    topo, r = TOPOLOGIES[int(rng.integers(len(TOPOLOGIES)))]
    case: dict[str, Any] = {
        "platoon.vehicles": int(rng.integers(3, 7)),
        "platoon.topology": topo,
        "platoon.predecessors": r,
        "sim.duration": 12.0,
        "sim.stop_on_collision": False,
        "comms.delay": float(rng.choice([0.0, 0.03, 0.05, 0.117])),
        "comms.seed": int(rng.integers(1000)),
        "comms.stale": str(rng.choice(["hold", "predict"])),
        "controller.delay_own_state": bool(rng.integers(2)),
        "vehicle.length": float(rng.choice([0.0, 0.45, 4.3])),
        "sensors.gap_noise": float(rng.choice([0.0, 0.05])),
        "sensors.speed_noise": float(rng.choice([0.0, 0.02])),
    }
    if rng.random() < 0.6:
        case["comms.rate"] = float(rng.choice([10.0, 25.0]))
        case["comms.timeout"] = float(rng.choice([0.15, 0.35]))
    if rng.random() < 0.4:
        case["comms.jitter"] = {"dist": "exponential", "mean": 0.02}
    if rng.random() < 0.5:
        case["comms.loss_model"] = "gilbert-elliott"
        case["comms.gilbert_elliott"] = {"p_gb": 0.1, "p_bg": 0.3}
    else:
        case["comms.loss"] = float(rng.choice([0.0, 0.2, 0.6]))
    if rng.random() < 0.5:
        case |= {
            "controller.rate": 10.0,
            "lowlevel.rate": 50.0,
            "lowlevel.jerk_limit": 2.0,
            "vehicle.accel_limits": [-3.0, 2.0],
        }
    if rng.random() < 0.5:  # the safety supervisor after every law (platoonlab.step.safety)
        case["safety.enabled"] = True
    if rng.random() < 0.6:  # injected faults and the gap check (platoonlab.step.gapcheck)
        kind = str(rng.choice(["stuck", "dropout", "bias", "noise", "spoof"]))
        case["faults"] = [
            {
                "kind": kind,
                "vehicle": int(rng.integers(1, case["platoon.vehicles"])),
                "start": float(rng.uniform(2.0, 6.0)),
                "duration": 4.0,
                "size": {"bias": 0.8, "noise": 0.5, "spoof": -2.0}.get(kind, 0.0),
            }
        ]
        case["gap_check.enabled"] = bool(rng.random() < 0.8)
    return case


def pipeline_run(cfg: Any) -> dict[str, np.ndarray]:
    """The run of ``cfg`` through control_step and the kernel's plant, in Python."""
    structure, kp, _ = build([cfg], seeds=[0])
    st = fresh_state(kp, 0)
    step = compiled_step(kp, st)
    law, fb = LawAddress(structure.law), LawAddress(structure.fb_law)
    n, ring = kp.p_init.shape[1], kp.ring
    p, v, a = kp.p_init[0].copy(), kp.v_init[0].copy(), np.zeros(n)
    allow, coef, length = kp.allow_rev[0], kp.coef[0], kp.length[0]
    stopped = np.array([v[i] <= 0.0 and not allow[i] for i in range(n)])
    gap, gap_rate = np.full(n, np.nan), np.zeros(n)
    out = {k: np.zeros((kp.n_steps + 1, n)) for k in ("p", "v", "a", "u", "du")}
    mode = np.zeros((kp.n_steps + 1, n), dtype=np.int8)
    for k in range(kp.n_steps + 1):
        slot = k % ring
        gap[1:] = p[:-1] - p[1:] - length[:-1]
        gap_rate[1:] = v[:-1] - v[1:]
        step(law, fb, kp, 0, k, slot, p, v, a, stopped, gap, gap_rate, st)
        for name, x in (("p", p), ("v", v), ("a", a), ("u", st.u_ll), ("du", st.dnom)):
            out[name][k] = x
        mode[k] = [mode_code(i, bool(st.fallback[i]), bool(stopped[i])) for i in range(n)]
        for i in range(n):
            p[i], v[i], a[i], u_app, stopped[i] = advance_c(
                p[i], v[i], a[i], st.u_ll[i], *coef[i], kp.vmax[0, i], allow[i], stopped[i]
            )
            st.hist[slot, i, 3] = u_app
    events = st.gs[:, gapcheck.RADAR_T : gapcheck.RADAR_T + gapcheck.N_EVENTS].copy()
    return out | {"mode": mode, "gc": events}


@pytest.mark.slow
@pytest.mark.parametrize("seed", range(8))
def test_the_pipeline_and_the_kernel_agree_to_the_last_bit(seed: int) -> None:
    case = random_case(np.random.default_rng(seed))
    cfg = make(case)
    structure, kp, _ = build([cfg], seeds=[0])
    ref = run_plan(structure, kp, keep=True, lockstep=False)
    got = pipeline_run(cfg)
    for name in ("p", "v", "a", "u", "mode"):
        np.testing.assert_array_equal(got[name], getattr(ref, name)[0], err_msg=f"{name} {case}")
    if ref.du is not None:
        np.testing.assert_array_equal(got["du"], ref.du[0], err_msg=f"du {case}")
    if ref.detections is not None:
        np.testing.assert_array_equal(got["gc"], ref.detections[0], err_msg=f"gc {case}")


def test_the_random_cases_reach_the_fallback_and_predict() -> None:
    """The cases above do exercise the fallback branch with prediction (else they prove
    less)."""
    seen = set()
    for seed in range(8):
        case = random_case(np.random.default_rng(seed))
        cfg = make(case)
        structure, kp, _ = build([cfg], seeds=[0])
        fb = run_plan(structure, kp, keep=False, lockstep=False).metric("fallback_episodes")
        if fb[0, 1:].sum() > 0:
            seen.add(("fallback", case["comms.stale"], case["controller.delay_own_state"]))
    assert any(s[1] == "predict" for s in seen), seen
    assert len(seen) >= 2, seen
