"""The co-simulation: same result object as the native engine, same motion within the
stated tolerance, traffic beside the platoon, a cut-in, and clear errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.config import Config
from platoonlab.errors import InputError, SimulationError
from platoonlab.sim import SimulationResult
from platoonlab.sumo import CutIn, HumanTraffic, SumoOptions, Traffic, simulate
from platoonlab.sumo.crossval import scenario
from platoonlab.sumo.network import straight_road


@pytest.fixture(scope="module")
def paper() -> Config:
    return platoonlab.load_config(Path(__file__).parents[2] / "examples" / "paper_tpf.toml")


@pytest.fixture(scope="module")
def paper_runs(paper: Config) -> tuple[SimulationResult, SimulationResult]:
    return platoonlab.simulate(paper), simulate(paper)


def test_same_result_type_and_outputs(paper_runs: tuple[SimulationResult, SimulationResult],
                                      tmp_path: Path) -> None:  # fmt: skip
    native, cosim = paper_runs
    assert isinstance(cosim, SimulationResult)
    assert cosim.p.shape[1] == native.p.shape[1] == 4
    assert list(cosim.to_frame().columns) == list(native.to_frame().columns)
    assert set(cosim.summary()) == set(native.summary())
    # Initial state of SimulationResult: at rest, gaps = standstill (spacing error 0).
    np.testing.assert_allclose(cosim.p[0], native.p[0], atol=1e-12)
    np.testing.assert_allclose(cosim.spacing_error[0, 1:], 0.0, atol=1e-12)
    assert list(cosim.plot()) == list(native.plot())  # the same figures
    assert list(tmp_path.iterdir()) == []  # drawn, nothing written


def test_paper_config_agrees_with_the_native_engine(
    paper_runs: tuple[SimulationResult, SimulationResult],
) -> None:
    # Tolerance of platoonlab.sumo.crossval (plant): 3% of each peak + 1e-3, plus a time
    # shift of dt times the largest speed change for positions and spacing errors.
    from platoonlab.sumo.crossval import PLANT_ATOL, PLANT_RTOL, compare

    native, cosim = paper_runs
    agreement = compare("paper", native, cosim, PLANT_RTOL, PLANT_ATOL, shift=0.01)
    assert agreement.ok, str(agreement)
    # The leader's speed follows its profile through two different lag discretisations:
    # the speed reached after the 0.1 m/s^2 step (5 s .. 15 s) is within 0.1%.
    k = round(15.0 / 0.01)
    assert cosim.v[k, 0] == pytest.approx(native.v[k, 0], rel=1e-3)
    # and both engines see the same events (the final stop's overshoot of vehicle 1).
    assert [c["vehicle"] for c in cosim.collisions] == [c["vehicle"] for c in native.collisions]
    for a, b in zip(cosim.collisions, native.collisions, strict=True):
        assert a["t"] == pytest.approx(b["t"], abs=0.1)


def test_traffic_on_the_other_lane_does_not_touch_the_platoon() -> None:
    cfg = scenario("acc", vehicles=3, duration=10.0)
    alone = simulate(cfg, SumoOptions(traffic=Traffic()))
    busy = simulate(cfg, SumoOptions(traffic=Traffic(humans=HumanTraffic(vehicles=4, speed=20.0))))
    np.testing.assert_array_equal(alone.p, busy.p)
    np.testing.assert_array_equal(alone.u, busy.u)


def test_cut_in_makes_the_acc_follower_brake() -> None:
    cfg = scenario("acc", vehicles=4, duration=12.0)
    base = simulate(cfg)
    cut = simulate(cfg, SumoOptions(traffic=Traffic(cut_in=CutIn(at=6.0, ahead_of=2))))
    k = round(6.0 / 0.01)
    np.testing.assert_array_equal(cut.u[:k], base.u[:k])
    # ACC on its range sensor (eq. of platoonlab.control.acc): the gap halves at the
    # cut-in, so follower 2 brakes hard; its predecessor is unaffected.
    assert cut.u[k:, 2].min() < base.u[k:, 2].min() - 1.0
    np.testing.assert_array_equal(cut.u[:, 1], base.u[:, 1])


def test_cut_in_hits_a_cacc_that_trusts_v2v_only() -> None:
    # The linear CACC uses the platoon's V2V positions, not its range sensor: it keeps
    # closing on the gap the intruder took, and SUMO's collision ends the run
    # (sim.stop_on_collision), reported as a collision with the intruder's SUMO id.
    cfg = scenario("acc", vehicles=4, duration=12.0).replace(
        {"controller": {"kind": "linear", "kp": 0.2, "kv": 0.8, "ka": 0.3}}
    )
    cut = simulate(cfg, SumoOptions(traffic=Traffic(cut_in=CutIn(at=6.0, ahead_of=2))))
    assert cut.stopped_early
    assert len(cut.collisions) == 1
    hit = cut.collisions[0]
    assert (hit["vehicle"], hit["other"]) == (2, "cutin")
    assert 6.0 < hit["t"] == pytest.approx(cut.t[-1], abs=0.011)


def test_cut_in_needs_a_follower() -> None:
    cfg = scenario("acc", vehicles=3, duration=2.0)
    with pytest.raises(SimulationError, match=r"cut_in.ahead_of: must be a follower 1..2, got 0"):
        simulate(cfg, SumoOptions(traffic=Traffic(cut_in=CutIn(at=1.0, ahead_of=0))))


def test_cut_in_after_the_end() -> None:
    cfg = scenario("acc", vehicles=3, duration=2.0)
    with pytest.raises(SimulationError, match=r"cut_in.at: must be <= sim.duration \(2 s\), got 5"):
        simulate(cfg, SumoOptions(traffic=Traffic(cut_in=CutIn(at=5.0, ahead_of=1))))


def test_user_network_too_short(tmp_path: Path, paper: Config) -> None:
    net = straight_road(tmp_path, 50.0)
    with pytest.raises(SimulationError, match=r"the route is 50 m long, the scenario needs \d+ m"):
        simulate(paper, SumoOptions(net=net.file))


def test_user_network_unknown_route(tmp_path: Path, paper: Config) -> None:
    net = straight_road(tmp_path, 500.0)
    with pytest.raises(InputError, match="unknown edge 'E9' in the route"):
        simulate(paper, SumoOptions(net=net.file, route=("E9",)))


def test_user_network_runs_like_the_generated_road(tmp_path: Path) -> None:
    cfg = scenario("ploeg", vehicles=3, duration=5.0)
    net = straight_road(tmp_path, 3000.0)
    np.testing.assert_array_equal(simulate(cfg, SumoOptions(net=net.file)).p, simulate(cfg).p)


def test_unknown_driver(paper: Config) -> None:
    with pytest.raises(
        SimulationError, match="unknown SUMO driver 'x' \\(known: platoonlab, plexe\\)"
    ):
        simulate(paper, SumoOptions(driver="x"))


def test_channels_and_sensors_are_the_native_ones(paper: Config) -> None:
    # 10 Hz beacons with 30% loss, a 0.25 s timeout and noisy sensors: the channel draws
    # depend on (seed, link, packet) only, so both engines lose the same packets and fall
    # back to ACC over the very same episodes, while their motions agree within tolerance.
    from platoonlab.sumo.crossval import PLANT_ATOL, PLANT_RTOL, compare

    cfg = paper.replace(
        {"comms.loss": 0.3, "comms.rate": 10.0, "comms.timeout": 0.25,
         "sensors.gap_noise": 0.02, "sensors.speed_noise": 0.01}
    )  # fmt: skip
    native, cosim = platoonlab.simulate(cfg), simulate(cfg)
    assert len(native.fallback) > 10
    assert cosim.fallback == native.fallback
    assert compare("lossy", native, cosim, PLANT_RTOL, PLANT_ATOL, shift=0.01).ok


def test_ballistic_positions_are_closer_to_exact_than_euler(
    paper: Config, paper_runs: tuple[SimulationResult, SimulationResult]
) -> None:
    # SUMO's Euler update p += v_{k+1} dt runs ahead by dt/2 times the speed gained; the
    # ballistic (trapezoidal) update does not, hence the default.
    native, ballistic = paper_runs
    euler = simulate(paper, SumoOptions(step_method="euler"))
    m = min(len(native.t), len(euler.t), len(ballistic.t))
    err_b = np.max(np.abs(ballistic.p[:m] - native.p[:m]))
    err_e = np.max(np.abs(euler.p[:m] - native.p[:m]))
    assert err_b < err_e / 5
    # Euler's lead is about dt/2 times the leader's speed gain (2.93 m/s in this scenario).
    assert err_e == pytest.approx(0.5 * 0.01 * np.max(native.v[:m, 0]), rel=0.1)


def test_progress_reports_every_hundred_steps() -> None:
    cfg = scenario("acc", vehicles=2, duration=3.0)
    calls: list[tuple[int, int]] = []
    simulate(cfg, SumoOptions(progress=lambda k, total: calls.append((k, total))))
    assert calls == [(k, 300) for k in (0, 100, 200, 300)]


def test_two_rate_loops_and_limits_as_the_native_engine() -> None:
    # examples/paper_tpf_platform.toml: 10 Hz controller, 50 Hz low-level loop with jerk
    # and acceleration limits, 10 Hz lossy beacons, noisy sensors.
    from platoonlab.sumo.crossval import PLANT_ATOL, PLANT_RTOL, compare

    cfg = platoonlab.load_config(Path(__file__).parents[2] / "examples" / "paper_tpf_platform.toml")
    native, cosim = platoonlab.simulate(cfg), simulate(cfg)
    agreement = compare("platform", native, cosim, PLANT_RTOL, PLANT_ATOL, shift=cfg.sim.dt)
    assert agreement.ok, str(agreement)
    # the followers' commands change only at the 50 Hz low-level ticks (every 2 steps)
    steps = round(1 / (cfg.lowlevel.rate * cfg.sim.dt))
    changes = np.nonzero(np.any(np.diff(cosim.u[:, 1:], axis=0) != 0, axis=1))[0] + 1
    assert len(changes) > 100
    assert np.all(changes % steps == 0)
