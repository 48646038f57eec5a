"""Maneuver runs in the native stepped engine (:mod:`platoonlab.sim.stepped`).

The examples complete (the leader's DONE), without collision, and the platoon settles to
its new desired spacing; the gaps open and close no faster than ``rate`` (tolerance
derived below); a cut-in is detected within two controller ticks, the supervisor holds the
range, and with ``stay`` the gap closes again. Each run is ~10-30 s of Python stepping.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcases import maneuver_config
from scipy import signal

from platoonlab.config import Config, load_config
from platoonlab.errors import SimulationError
from platoonlab.maneuver.plan import build_plan
from platoonlab.sim import SimulationResult, simulate
from platoonlab.sim.engine import run_batch

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
pytestmark = pytest.mark.slow

_RUNS: dict[str, SimulationResult] = {}


def example(name: str) -> SimulationResult:
    """The run of ``examples/<name>.toml`` (simulated once per session)."""
    if name not in _RUNS:
        _RUNS[name] = simulate(load_config(EXAMPLES / f"{name}.toml"))
    return _RUNS[name]


def times(result: SimulationResult, code: str) -> list[float]:
    return [ev["t"] for ev in result.maneuver_events if ev["code"] == code]


@pytest.mark.parametrize("name", ["join_tail", "join_middle", "leave_middle", "cut_in"])
def test_each_example_completes_without_collision_and_settles(name: str) -> None:
    r = example(name)
    assert times(r, "done"), r.maneuver_events
    assert r.collisions == []
    assert not r.stopped_early
    man = r.config.maneuvers[0]
    assert r.lanes is not None
    lanes = r.lanes[-1]
    in_lane = [i for i in range(1, r.n) if lanes[i] == 0]
    # the new desired spacing, lane-aware: every vehicle in the lane within the tolerance
    assert np.all(np.abs(r.spacing_error[-1, in_lane]) < man.tolerance), r.spacing_error[-1]
    if man.kind == "leave":
        assert lanes[man.vehicle] == 1
        assert np.isnan(r.spacing_error[-1, man.vehicle])  # nothing ahead of it in lane 1
    else:
        assert np.all(lanes == 0)


def step_peak(cfg: Config, receiver: int, present: frozenset[int]) -> float:
    """max_t y(t) of the unit step response from receiver's desired gap to its gap.

    Derivation: the vehicles ahead of the receiver R do not listen to it (TPF), so R's
    deviation x obeys ``tau x''' + x'' = u`` with ``u = -Σ_j [kp (x - D(t - Δ_o)) + (kv + kp
    H_j) x' + ka x'']`` over its neighbours j (H_j: the headways of the slots between them
    that count R's own speed, as :func:`platoonlab.control.linear.linear_law` does) and the
    own states delayed by Δ (first-order Padé). A ramp ``D = rate t`` then gives a gap rate
    ``rate y(t)``: the gap can exceed ``rate`` only by ``rate (max y - 1)``.
    """
    sets = build_plan(cfg).neighbors(present)[receiver]
    v = cfg.vehicles[receiver]
    kp, kv, ka = (float(getattr(v.gains, g)) for g in ("kp", "kv", "ka"))
    n = len(sets)
    hsum = sum(
        sum(cfg.vehicles[k].headway for k in range(j + 1, receiver + 1) if k not in sets)
        for j in sets
    )
    delay = cfg.delay if cfg.controller.delay_own_state else 0.0
    pade_num, pade_den = [-delay / 2, 1.0], [delay / 2, 1.0]
    loop_num = np.polymul([n * ka, n * kv + kp * hsum, n * kp], pade_num)
    plant_den = np.polymul([v.tau, 1.0, 0.0, 0.0], pade_den)
    den = np.polyadd(plant_den, loop_num)
    num = np.polymul([n * kp], pade_num)
    _, y = signal.step((num, den), T=np.linspace(0, 80, 8001))
    return float(np.max(y))


@pytest.mark.parametrize(("name", "receiver"), [("join_middle", 3), ("leave_middle", 3)])
def test_the_gap_opens_and_closes_no_faster_than_the_rate(name: str, receiver: int) -> None:
    r = example(name)
    man = r.config.maneuvers[0]
    t0 = times(r, "join_accept" if man.kind == "join" else "left")[0]
    t1 = times(r, "merged" if man.kind == "join" else "done")[0]
    dt = r.config.sim.dt
    win = (r.t > t0 + 1.5 * dt) & (r.t < t1 - 0.05)  # after the lane change's jump
    g = r.gap[win, receiver]
    rate = np.diff(g) / dt
    before = frozenset(range(r.n)) - ({man.vehicle} if man.kind == "join" else set())
    after = frozenset(range(r.n)) - ({man.vehicle} if man.kind == "leave" else set())
    peak = max(step_peak(r.config, receiver, s) for s in (before, after))
    # + the own-speed term of the desired gap: h_R |a_R| (R slows down to open the gap)
    own = r.config.vehicles[receiver].headway * np.max(np.abs(r.a[win, receiver]))
    bound = man.rate * max(peak, 1.0) + own
    assert np.max(np.abs(rate)) <= bound, (np.max(np.abs(rate)), bound)
    assert np.max(np.abs(rate)) > 0.3 * man.rate  # it did open / close


@pytest.mark.parametrize("ctrl_rate", [None, 10.0])
def test_a_cut_in_is_detected_within_two_controller_ticks(ctrl_rate: float | None) -> None:
    updates: dict[str, Any] = {"vehicle.length": 4.5, "safety.enabled": True}
    if ctrl_rate is not None:
        updates |= {"controller.rate": ctrl_rate, "lowlevel.rate": 50.0}
    cfg = maneuver_config(
        [{"kind": "cut_in", "vehicle": 2, "start": 2.0, "stay": 4.0, "rate": 2.0}],
        updates | {"sim.duration": 12.0},
        speed=20.0,
    )
    r = simulate(cfg)
    enter = 2.0 + cfg.maneuvers[0].lane_change
    tick = 1.0 / ctrl_rate if ctrl_rate else cfg.sim.dt
    detected = times(r, "cut_in_detected")
    assert len(detected) == 1
    assert enter <= detected[0] <= enter + 2 * tick + 1e-9
    assert r.traffic is not None
    assert r.traffic.lane[-1, 0] == 1  # it changed out again


def test_the_supervisor_holds_the_cut_in_range_and_the_gap_closes_again() -> None:
    r = example("cut_in")
    f = r.config.maneuvers[0].vehicle
    assert np.nanmin(r.gap[:, f]) >= r.config.safety.standstill
    assert r.interventions  # it braked for the intruder
    codes = [ev["code"] for ev in r.maneuver_events]
    assert codes[0] == "cut_in_detected"
    assert codes[-3:] == ["cut_out_detected", "gap_closed", "done"]


def test_an_intruder_that_brakes_hits_the_follower_without_the_supervisor() -> None:
    """The case the supervisor is for: an intruder braking at 3 m/s^2 for 2 s collides
    with its follower when only the law (which tracks the V2V platoon) acts, and does not
    when the supervisor does; its min range stays >= safety.standstill."""
    man = {"kind": "cut_in", "vehicle": 2, "start": 2.0, "accel": -3.0, "brake": 2.0}
    base = {"vehicle.length": 4.5, "sim.duration": 15.0, "sim.stop_on_collision": False}
    off = simulate(maneuver_config([man], base | {"safety.enabled": False}, speed=20.0))
    on = simulate(maneuver_config([man], base | {"safety.enabled": True}, speed=20.0))
    assert any(ev.get("intruder") == 0 for ev in off.collisions), off.collisions
    assert on.collisions == []
    assert np.nanmin(on.gap[:, 2]) >= on.config.safety.standstill


def test_without_stay_the_platoon_re_forms_around_the_intruder() -> None:
    cfg = maneuver_config(
        [{"kind": "cut_in", "vehicle": 2, "start": 2.0, "rate": 2.0}],
        {"vehicle.length": 4.5, "safety.enabled": True, "sim.duration": 50.0},
        speed=20.0,
    )
    r = simulate(cfg)
    codes = [ev["code"] for ev in r.maneuver_events]
    assert codes == ["cut_in_detected", "gap_open", "done"]
    assert r.collisions == []
    # the V2V gap of 2 behind 1 holds the room E = L + d + h v on top of its own h v + d
    v = r.v[-1, 2]
    room = 4.5 + 0.6 + 0.78 * 20.0
    v2v = r.p[-1, 1] - 4.5 - r.p[-1, 2]
    assert v2v == pytest.approx(room + 0.78 * v + 0.6, abs=0.3)


def test_the_batch_kernels_refuse_maneuvers() -> None:
    cfg = load_config(EXAMPLES / "join_tail.toml")
    with pytest.raises(SimulationError, match="maneuvers: the batch kernels do not run"):
        run_batch([cfg])


@pytest.mark.parametrize("updates", [{}, {"safety.enabled": True, "controller.rate": 10.0}])
def test_the_stepped_engine_is_the_kernel_when_no_maneuver_acts(updates: dict[str, Any]) -> None:
    """A cut-in that starts at the last step changes nothing: the stepped engine's
    trajectories are then the batch kernel's to the last bit (the same pipeline, plant and
    gaps), on the paper's scenario."""
    paper = load_config(EXAMPLES / "paper_tpf.toml").replace(
        {"sim.duration": 20.0, "vehicle.length": 0.45, **updates}
    )
    last = paper.sim.duration - paper.sim.dt
    cfg = paper.replace({"maneuvers": [{"kind": "cut_in", "vehicle": 2, "start": last}]})
    ref = simulate(paper)
    got = simulate(cfg)
    assert got.maneuver_events == []
    for name in ("p", "v", "a", "u", "mode", "gap"):
        np.testing.assert_array_equal(getattr(got, name), getattr(ref, name), err_msg=name)
    if ref.safety_departure is not None:
        np.testing.assert_array_equal(got.safety_departure, ref.safety_departure)


@pytest.mark.parametrize("name", ["leave_middle", "join_middle"])
def test_the_middle_maneuvers_complete_with_the_supervisor_on(name: str) -> None:
    # The supervisor hears the nearest slot ahead still in the platoon (sup_src): with the
    # fixed i - 1 a leave's rear vehicle lost its predecessor's acceleration at LEFT and the
    # barrier held it ~1.5 m behind the closed gap for good (no GAP_CLOSED, no DONE).
    cfg = load_config(EXAMPLES / f"{name}.toml").replace({"safety.enabled": True})
    res = simulate(cfg)
    assert times(res, "done"), res.maneuver_events
    assert not res.collisions
    assert float(np.nanmin(res.gap[:, 1:])) >= cfg.safety.standstill
    # the leaver's own command is the maneuver's override, never the supervisor's
    overridden = res.lanes[:, 1:] == 1 if res.lanes is not None else None
    assert overridden is not None
    assert res.safety_departure is not None
    assert np.all(res.safety_departure[:, 1:][overridden & (res.t[:, None] > 8.0)] == 0.0)
