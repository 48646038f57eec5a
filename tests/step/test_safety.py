"""The safety supervisor (platoonlab.step.safety): its guarantee over random scenarios, the
collision example, the runtime's use of the same stage, and its config errors.

The guarantee (module docstring of platoonlab.step.safety): with the supervisor on, every
follower's gap stays >= safety.standstill at every sample. The simulator's plant is the exact
ZOH of the lag model the proof assumes and commands are held over whole steps, so the only
slack is floating-point rounding of positions of at most ~1e3 m: TOL = 1e-9 m.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from platoonlab.config import load_config, parse
from platoonlab.errors import ConfigError
from platoonlab.sim import simulate
from platoonlab.step import safety

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = ROOT / "examples"
TOL = 1e-9  # [m], see the module docstring
D_MIN = 0.2  # [m]
B = 3.0  # [m/s^2], own and predecessor's deceleration

LAWS: dict[str, dict[str, Any]] = {
    "linear": {"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41},
    "acc": {"kind": "acc", "kp": 0.3, "kv": 0.9, "headway": 1.2},
    "ploeg": {"kind": "ploeg"},
    "user": {"kind": "my_controller.py:MyController", "kp": 0.2, "kd": 0.7, "kff": 0.5},
}


def scenario(
    law: str, brake: float, *, on: bool, delay: float = 0.05, loss: float = 0.0,
    jitter: float = 0.0, gain: float = 1.0, cruise: float = 3.0,
) -> Any:  # fmt: skip
    """The paper's platoon behind a leader that reaches ``cruise`` m/s at 0.5 m/s^2 and
    brakes to a stop at ``brake`` [m/s^2] (>= -B, the assumption) from t = 15 s."""
    ctrl = dict(LAWS[law])
    for k in ("kp", "kv", "kd"):
        if k in ctrl:
            ctrl[k] = ctrl[k] * gain
    comms: dict[str, Any] = {"delay": delay, "loss": loss, "seed": 7}
    if jitter > 0.0:
        comms |= {"rate": 25.0, "timeout": 0.5, "jitter": {"dist": "exponential", "mean": jitter}}
    doc = {
        "platoon": {"vehicles": 4, "topology": "mpf", "predecessors": 2},
        "vehicle": {"tau": 0.9, "length": 0.0},
        "spacing": {"policy": "cth", "headway": 0.78, "standstill": 0.6},
        "controller": ctrl,
        "comms": comms,
        "leader": {
            "segments": [
                {"kind": "step", "start": 2.0, "end": 2.0 + cruise / 0.5, "value": 0.5},
                {"kind": "brake-to-stop", "start": 15.0, "value": brake},
            ]
        },
        "sim": {"duration": 30.0, "dt": 0.01, "stop_on_collision": False},
        "safety": {"enabled": on, "decel": B, "pred_decel": B, "standstill": D_MIN},
    }
    return parse(doc, source=EXAMPLES / "custom_controller.toml")


def min_gap(result: Any) -> float:
    return float(np.nanmin(result.gap[:, 1:]))


@pytest.mark.slow
@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    law=st.sampled_from(sorted(LAWS)),
    brake=st.floats(-B, -0.1),
    delay=st.sampled_from([0.0, 0.05, 0.2]),
    loss=st.sampled_from([0.0, 0.3, 0.8]),
    jitter=st.sampled_from([0.0, 0.05]),
    gain=st.sampled_from([0.3, 1.0, 4.0]),
)
def test_the_gap_never_falls_below_the_safe_gap_with_the_supervisor(
    law: str, brake: float, delay: float, loss: float, jitter: float, gain: float
) -> None:
    cfg = scenario(law, brake, on=True, delay=delay, loss=loss, jitter=jitter, gain=gain)
    res = simulate(cfg)
    assert not res.collisions
    assert min_gap(res) >= D_MIN - TOL, (law, brake, delay, loss, jitter, gain, min_gap(res))


@pytest.mark.slow
@pytest.mark.parametrize("law", ["linear", "user"])
def test_the_same_scenarios_collide_without_it(law: str) -> None:
    """A hard brake with weak spacing gains: off it collides (so the test above can fail),
    on it keeps the safe gap."""
    off = simulate(scenario(law, -B, on=False, gain=0.3, delay=0.2))
    assert off.collisions, min_gap(off)
    on = simulate(scenario(law, -B, on=True, gain=0.3, delay=0.2))
    assert min_gap(on) >= D_MIN - TOL
    assert on.interventions


@pytest.mark.slow
def test_the_collision_example_completes_safely_and_shows_the_intervention() -> None:
    bad = simulate(load_config(EXAMPLES / "collision_brake.toml"))
    assert bad.collisions
    assert bad.collisions[0]["vehicle"] == 1
    assert bad.safety_departure is None
    assert bad.interventions == []
    res = simulate(load_config(EXAMPLES / "collision_brake_safe.toml"))
    assert not res.collisions
    assert not res.stopped_early
    assert min_gap(res) >= res.config.safety.standstill - TOL
    ones = [ep for ep in res.interventions if ep["vehicle"] == 1]
    assert ones, res.interventions
    ep = ones[0]
    # it acts before the collision time of the run without it, on the braking phase
    assert 40.0 <= ep["start"] <= bad.collisions[0]["t"]
    assert ep["duration"] > 0.0
    assert 0.0 < ep["max_departure"] <= res.config.safety.accel + res.config.safety.decel
    row = res.vehicle_metrics[1]
    assert row["interventions"] >= 1
    assert row["max_intervention"] == pytest.approx(max(e["max_departure"] for e in ones))
    assert "interventions" in res.summary()


def test_the_stage_lets_a_far_vehicle_through_and_brakes_a_close_one() -> None:
    cfg = scenario("linear", -1.0, on=True)
    sf = safety.vehicle_rows(cfg, 0.0, 0.0, math.inf, 0.01)
    far = safety.supervise(0.5, 1, sf, 50.0, 0.0, 3.0, 0.0, 0.0, 0.0)
    assert far == 0.5
    close = safety.supervise(0.5, 1, sf, 0.5, -1.0, 3.0, 0.0, 0.0, 0.0)
    assert close == -B
    assert safety.supervise(math.nan, 1, sf, 50.0, 0.0, 3.0, 0.0, 0.0, 0.0) == -B
    # the floor: no follower brakes harder than its follower assumes (pred_decel)
    assert safety.supervise(-10.0, 1, sf, 50.0, 0.0, 3.0, 0.0, 0.0, 0.0) == -B
    # a fresh broadcast that the predecessor is not braking lowers the ceiling less
    h_stale = safety.barrier(1, sf, 3.0, 0.0, 3.0, 0.0, math.nan, math.inf)
    h_fresh = safety.barrier(1, sf, 3.0, 0.0, 3.0, 0.0, 0.0, 0.0)
    assert h_fresh > h_stale


@pytest.mark.slow
def test_the_runtime_supervisor_applies_the_same_stage() -> None:
    from platoonlab.runtime.fusion import Estimate
    from platoonlab.runtime.supervisor import Beacon, Supervisor

    cfg = load_config(EXAMPLES / "collision_brake_safe.toml").replace({"controller.rate": 10.0})
    sup = Supervisor(cfg, 1)
    assert sup.safety
    est = Estimate(20.0, 100.0, 3.0, 0.0, 0.8, -1.5)  # closing at 1.5 m/s, 0.8 m away
    beacons = {0: Beacon(19.95, 100.8, 1.5, -0.2, -0.2)}
    dec = sup.decide(20.0, est, est, 0.0, beacons, running=True, dt=0.1)
    assert dec.departure > 0.0
    u_nom = dec.u + dec.departure
    sf = safety.vehicle_rows(cfg, 0.1, 1.0 / cfg.lowlevel.rate, math.inf, cfg.sim.dt)
    want = safety.supervise(u_nom, 1, sf, 0.8, -1.5, 3.0, 0.0, -0.2, 0.05)
    assert dec.u == want
    off = Supervisor(cfg.replace({"safety.enabled": False}), 1)
    assert not off.safety
    assert off.decide(20.0, est, est, 0.0, beacons, running=True, dt=0.1).departure == 0.0


@pytest.mark.slow
def test_sumo_with_the_supervisor_does_not_collide() -> None:
    pytest.importorskip("libsumo", reason="the sumo extra (libsumo) is not installed")
    pytest.importorskip("sumo", reason="the sumo extra is not installed")
    cfg = load_config(EXAMPLES / "collision_brake_safe.toml").replace({"sim.engine": "sumo"})
    from platoonlab.sumo.engine import simulate as simulate_sumo

    res = simulate_sumo(cfg)
    assert not res.collisions
    assert float(np.nanmin(res.gap[:, 1:])) >= cfg.safety.standstill - 1e-6


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"decel": -1.0}, "safety.decel"),
        ({"decel": math.nan}, "safety.decel"),
        ({"decel": 4.0, "pred_decel": 3.0}, "safety.decel"),
        ({"brake": 3.0}, "safety.brake"),
        ({"enabled": "yes"}, "safety.enabled: must be \"auto\", true or false, got 'yes'"),
        ({"enabled": 1}, 'safety.enabled: must be "auto", true or false, got 1'),
    ],
)
def test_bad_safety_tables_are_one_line_errors(table: dict[str, Any], message: str) -> None:
    doc = {
        "platoon": {"vehicles": 3, "topology": "pf"},
        "vehicle": {"tau": 0.5},
        "spacing": {"policy": "cth", "headway": 0.8, "standstill": 1.0},
        "controller": {"kind": "linear", "kp": 0.2, "kv": 0.7, "ka": 0.0},
        "sim": {"duration": 1.0, "dt": 0.01},
        "safety": table,
    }
    with pytest.raises(ConfigError) as err:
        parse(doc)
    text = str(err.value)
    assert message in text, text
    assert "\n" not in text, text


def test_a_vehicle_that_cannot_brake_at_decel_is_refused() -> None:
    cfg = scenario("linear", -1.0, on=True).replace({"vehicle.accel_limits": [-2.0, 2.0]})
    with pytest.raises(ConfigError, match=r"safety.decel: vehicle 1 cannot brake at 3.0"):
        safety.vehicle_rows(cfg, 0.0, 0.0, math.inf, 0.01)


def test_the_default_decel_is_the_followers_braking_limit() -> None:
    # examples/paper_tpf_platform.toml limits every vehicle to -1.0 m/s^2: the supervisor
    # (on in launch) must take that as b rather than refuse the platform's own config.
    cfg = scenario("linear", -0.5, on=True).replace(
        {"vehicle.accel_limits": [-1.0, 0.5], "safety.decel": None, "safety.pred_decel": None}
    )
    rows = safety.vehicle_rows(cfg, 0.1, 0.02, math.inf, 0.01)
    assert rows[1:, safety.DECEL].tolist() == [1.0] * (cfg.n - 1)
    assert rows[1:, safety.PRED_DECEL].tolist() == [1.0] * (cfg.n - 1)
    assert rows[1:, safety.ACCEL].tolist() == [0.5] * (cfg.n - 1)
    res = simulate(cfg)
    assert not res.collisions
    assert float(np.nanmin(res.gap[:, 1:])) >= D_MIN - 1e-9
