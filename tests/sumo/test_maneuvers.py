"""``[[maneuvers]]`` under ``--engine sumo``: SUMO moves the vehicles and changes their
lanes, the protocol is the native engine's, so both engines tell the same story.

The platoon is the paper's TPF platoon (examples/join_tail.toml: linear law, table
two_pf_parameters, Δ = 0.05 s) cruising at 10 m/s, controller at every step (dt = 0.01 s).
The engines differ only in the plant (SUMO's backward-Euler lag and ballistic update against
the exact ZOH, :mod:`platoonlab.sumo.crossval`), so:

* the protocol's messages are the same, in the same order, from the same senders to the
  same receivers; the cut-in is detected (and its cut-out) within 2 controller ticks;
* the lanes are the same at every step (a lane change is seen one step after the agent's
  tick in both), and SUMO's intruder changes lanes at the native intruder's steps;
* each follower's minimum lane-aware range agrees within the plant tolerance of the
  cross-validation: ``plant_rtol`` (3 %) of that range's excursion over the run, plus
  ``PLANT_ATOL`` (1 mm), plus one step's shift of the range (its largest change in one
  step, lane changes aside).
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import platoonlab
from platoonlab.config import Config, parse
from platoonlab.errors import SimulationError
from platoonlab.maneuver.traffic import ABSENT
from platoonlab.sim import SimulationResult
from platoonlab.sumo import SumoOptions, simulate
from platoonlab.sumo.crossval import PLANT_ATOL, plant_rtol
from platoonlab.sumo.network import straight_road

ROOT = Path(__file__).resolve().parents[2]

PLATOON = """
[platoon]
vehicles = 4
topology = "mpf"
predecessors = 2

[vehicle]
tau = 0.9
length = 0.0

[spacing]
headway = 0.78
standstill = 0.6

[controller]
kind = "linear"
kp = 0.1
kv = 0.61
ka = 0.41

[comms]
delay = 0.05

[sim]
duration = {duration}
dt = 0.01
initial = {{ speeds = [10.0, 10.0, 10.0, 10.0] }}
"""

# The intruder cuts in front of slot 2 at 5 s (in lane 0 at 7 s) and passes after 30 s;
# the gap opens at 2 m/s for the intruder (E = 4.5 + 0.6 + 0.78 x 10 = 12.9 m). The other
# cuts in front of slot 1, brakes at -0.3 m/s^2 for 1 s and stays; the safety supervisor
# holds slot 1's range while the gap opens (the linear law follows V2V only).
CUT_IN_PASS = """
[[maneuvers]]
kind = "cut_in"
vehicle = 2
start = 5.0
lane_change = 2.0
rate = 2.0
length = 4.5
stay = 30.0
"""
CUT_IN_STAY = """
[safety]
enabled = true

[[maneuvers]]
kind = "cut_in"
vehicle = 1
start = 3.0
lane_change = 1.0
rate = 2.0
length = 4.5
accel = -0.3
brake = 1.0
"""
JOIN_MIDDLE = """
[[maneuvers]]
kind = "join"
vehicle = 2
start = 5.0
rate = 1.0
behind = 10.0
"""
LEAVE_MIDDLE = """
[[maneuvers]]
kind = "leave"
vehicle = 2
start = 5.0
rate = 1.0
accel = -0.5
"""

CASES = {
    "cut_in_pass": (CUT_IN_PASS, 70.0),
    "cut_in_stay": (CUT_IN_STAY, 35.0),
    "join_middle": (JOIN_MIDDLE, 36.0),
    "leave_middle": (LEAVE_MIDDLE, 33.0),
}
EXPECTED = {
    "cut_in_pass": ["cut_in_detected", "gap_open", "cut_out_detected", "gap_closed", "done"],
    "cut_in_stay": ["cut_in_detected", "gap_open", "done"],
    "join_middle": [
        "join_request",
        "join_accept",
        "gap_open",
        "in_position",
        "merge",
        "merged",
        "done",
    ],
    "leave_middle": ["leave_request", "leave_accept", "left", "gap_closed", "done"],
}


def config(case: str) -> Config:
    maneuver, duration = CASES[case]
    return parse(tomllib.loads(PLATOON.format(duration=duration) + maneuver))


@pytest.fixture(scope="module", params=sorted(CASES))
def runs(request: pytest.FixtureRequest) -> tuple[str, SimulationResult, SimulationResult]:
    cfg = config(request.param)
    return request.param, platoonlab.simulate(cfg), simulate(cfg)


def _story(result: SimulationResult) -> list[tuple[str, int, int]]:
    return [(e["code"], e["sender"], e["receiver"]) for e in result.maneuver_events]


@pytest.mark.slow
def test_the_same_messages_in_the_same_order(
    runs: tuple[str, SimulationResult, SimulationResult],
) -> None:
    case, native, cosim = runs
    assert [code for code, _, _ in _story(native)] == EXPECTED[case]  # it completes (DONE)
    assert _story(cosim) == _story(native)
    tick = native.config.sim.dt  # the controller runs at every step here
    for a, b in zip(native.maneuver_events, cosim.maneuver_events, strict=True):
        if a["code"] in ("cut_in_detected", "cut_out_detected"):
            assert abs(a["t"] - b["t"]) <= 2 * tick + 1e-9, (a, b)
    assert cosim.collisions == native.collisions == []
    # with the supervisor on (cut_in_stay), it steps in for the same vehicles at the same ticks
    assert [x["vehicle"] for x in cosim.interventions] == [
        x["vehicle"] for x in native.interventions
    ]
    for a, b in zip(native.interventions, cosim.interventions, strict=True):
        assert abs(a["start"] - b["start"]) <= 2 * tick + 1e-9, (a, b)
    assert bool(native.interventions) == case.endswith("stay")


@pytest.mark.slow
def test_lanes_and_the_intruder_lane_changes_are_the_native_ones(
    runs: tuple[str, SimulationResult, SimulationResult],
) -> None:
    case, native, cosim = runs
    assert cosim.lanes is not None
    assert native.lanes is not None
    assert cosim.lanes.shape == native.lanes.shape == (len(native.t), 4)
    np.testing.assert_array_equal(cosim.lanes, native.lanes)
    if case.startswith("cut_in"):
        assert cosim.traffic is not None
        assert native.traffic is not None
        np.testing.assert_array_equal(cosim.traffic.lane, native.traffic.lane)
        cut = native.config.maneuvers[0]
        lane = cosim.traffic.lane[:, 0]
        dt = native.config.sim.dt
        assert lane[round(cut.start / dt) - 1] == ABSENT
        assert lane[round(cut.start / dt)] == 1  # on the road, beside the gap
        assert lane[round((cut.start + cut.lane_change) / dt)] == 0  # SUMO changed it
        # its place in the gap at the start, as the native engine spawns it
        k = round(cut.start / dt)
        assert cosim.traffic.p[k, 0] == pytest.approx(native.traffic.p[k, 0], abs=1e-4)
    else:
        assert cosim.traffic is None


JUMP = 1.0
"""[m] a range change in one step (0.01 s) larger than this is another vehicle ahead (a lane
change), not motion: no relative speed below 100 m/s moves it that far."""


def range_tolerance(result: SimulationResult, i: int) -> float:
    """The plant tolerance on follower ``i``'s range [m] (see the module docstring): its
    rate from the steps without a change of the vehicle ahead."""
    g = result.gap[:, i]
    ok = np.isfinite(g)
    step = np.abs(np.diff(g))
    motion = step[np.isfinite(step) & (step < JUMP)]
    excursion = float(np.max(g[ok]) - np.min(g[ok]))
    return plant_rtol(result.config) * excursion + PLANT_ATOL + float(np.max(motion))


@pytest.mark.slow
def test_minimum_ranges_agree_within_the_plant_tolerance(
    runs: tuple[str, SimulationResult, SimulationResult],
) -> None:
    _, native, cosim = runs
    for i in range(1, native.n):
        tol = range_tolerance(native, i)
        assert tol < 1.0  # the bound means something next to gaps of 2-20 m
        assert np.nanmin(cosim.gap[:, i]) == pytest.approx(np.nanmin(native.gap[:, i]), abs=tol)


def test_plexe_driver_refuses_maneuvers() -> None:
    with pytest.raises(
        SimulationError, match=r"sumo.driver = 'plexe' cannot run \[\[maneuvers\]\]"
    ):
        simulate(config("cut_in_stay"), SumoOptions(driver="plexe"))


def test_a_one_lane_network_cannot_hold_a_maneuver(tmp_path: Path) -> None:
    net = straight_road(tmp_path, 3000.0, lanes=1)
    with pytest.raises(SimulationError, match="maneuvers beside the platoon need 2 lanes"):
        simulate(config("join_middle"), SumoOptions(net=net.file))


def _cli(config: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "platoonlab", "simulate", str(config), "-o", str(out),
         "--no-plots", *extra],
        capture_output=True, text=True, check=False, cwd=ROOT,
    )  # fmt: skip


@pytest.mark.slow
def test_cli_example_cut_in_with_the_sumo_engine(tmp_path: Path) -> None:
    # The done-when: `platoonlab simulate examples/cut_in.toml --engine sumo`.
    example = ROOT / "examples" / "cut_in.toml"
    sumo_out, native_out = tmp_path / "sumo", tmp_path / "native"
    proc = _cli(example, sumo_out, "--engine", "sumo")
    assert proc.returncode == 0, proc.stderr
    assert "MANEUVER 0: cut_in of slot 2 from 5 s, DONE at" in proc.stdout
    assert _cli(example, native_out).returncode == 0
    ours, theirs = (json.loads((d / "summary.json").read_text()) for d in (sumo_out, native_out))
    assert ours["maneuvers"][0]["done"] is True
    codes = [[e["code"] for e in s["maneuver_events"]] for s in (ours, theirs)]
    assert codes[0] == codes[1]
    for name in ("trajectory", "traffic"):  # the same files, columns and rows
        a, b = (pd.read_parquet(d / f"{name}.parquet") for d in (sumo_out, native_out))
        assert list(a.columns) == list(b.columns)
        assert len(a) == len(b)
