"""The paper's platoon on real ROS 1 robots (the world node) through the bridges.

One real-time run, shared by the tests of this module (about 25 s of wall clock): a
``rosmaster`` on loopback, the world node with four Magni-like robots, one bridge per robot,
``rosbag record`` of every robot topic, and ``platoonlab launch``'s platform with
``adapter = "ros1"``. The leader profile is the paper's shape (accelerate, a half-sine
deceleration disturbance) compressed to 9 s so that the test runs in real time, as a robot
must. At ``T_KILL`` the last follower's vehicle process is SIGKILLed; at ``T_ESTOP`` the GCS
sends an e-stop.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from _rosgraph import RosGraph, free_port, require_ros
from rosbags.rosbag1 import Reader
from rosbags.typesys import Stores, get_typestore

import platoonlab
from platoonlab.config import Config, load_config
from platoonlab.io import bags
from platoonlab.runtime.launch import Platform
from platoonlab.scenario import initial_state

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_tpf.toml"
T_KILL = 9.0  # [s after START] SIGKILL of the last follower's vehicle process
T_ESTOP = 10.5  # [s after START] GCS e-stop
T_END = 12.0  # [s after START]
KILLED = 3
ODOM_NOISE, IMU_NOISE, SCAN_NOISE = 0.005, 0.02, 0.005  # [m/s], [m/s^2], [m]
GAP_TOLERANCE = 0.12
"""Largest |true - simulated| gap [m] before T_KILL (see test_gaps_follow_simulation)."""
GAP_RMS_TOLERANCE = 0.05
"""RMS of the same difference [m]."""
WATCHDOG_DEADLINE = 0.2  # [s] issue 8: zero speed within 200 ms of the silence


class RosPlatform(Platform):
    """The launch platform with the ros1 adapter loaded into each vehicle process."""

    t0_ns = 0

    def vehicle_argv(self, i: int) -> list[str]:
        argv = super().vehicle_argv(i)
        argv[argv.index("platoonlab.runtime.vehicle")] = "platoonlab.ros1.vehicle"
        return argv

    def start(self) -> None:
        """As :meth:`Platform.start`, keeping platform time 0 of the START it sends."""
        if not self.backend.wait_alive(self.startup_timeout):
            raise RuntimeError(f"no heartbeat from every vehicle: {self.backend.alive()}")
        self.t0_ns = int(self.backend.command("start").t0_ns)


def config_text() -> str:
    """The paper's platoon, gains, topology and delay, with a 9 s real-time leader profile."""
    paper = PAPER.read_text(encoding="utf-8")
    head = paper[: paper.index("[[leader.segments]]")]
    ports = [free_port() for _ in range(5)]
    vehicles = ", ".join(f'"tcp/127.0.0.1:{p}"' for p in ports[1:])
    return (
        head
        + f"""
[[leader.segments]]
kind = "step"
start = 1.0
end = 3.5
value = 0.2            # m/s^2: up to 0.5 m/s, half a Magni's top speed

[[leader.segments]]
kind = "half-sine"
start = 5.0
amplitude = -0.1       # m/s^2: the paper's deceleration disturbance, scaled to the lab
omega = 1.0

[sensors]
speed_noise = {ODOM_NOISE}
accel_noise = {IMU_NOISE}
gap_noise = {SCAN_NOISE}

[sim]
duration = {T_END}
dt = 0.01

[safety]
enabled = false        # the law's own run, held to the simulation (README "Safety")

[runtime]
key = "ros1-bridge-test-key-0123456789"
gcs_listen = "tcp/127.0.0.1:{ports[0]}"
vehicle_listen = [{vehicles}]
adapter = "ros1"
estop_decel = 0.5      # m/s^2: the vehicle's own e-stop braking, slower than the bridge

[experiment]
preset = "ros"
range_offset = 0.2
"""
    )


@dataclass
class Run:
    config: Config
    config_path: Path
    bag: Path  # the ROS 1 bag of rosbag record
    platform_bag: Path
    t0_ns: int  # platform time 0 (the GCS START), wall clock
    kill_ns: int  # SIGKILL of vehicle KILLED, wall clock
    estop_ns: int  # e-stop sent by the GCS, wall clock
    logs: dict[str, str]


def world_args(config: Config) -> list[str]:
    pos, _ = initial_state(config)
    return [
        "--robots", str(config.n),
        "--positions", ",".join(f"{p:.6f}" for p in pos),
        "--tau", ",".join(str(v.tau) for v in config.vehicles),
        "--lengths", ",".join(str(v.length) for v in config.vehicles),
        "--lidar-offset", "0.2",
        "--odom-noise", str(ODOM_NOISE),
        "--imu-noise", str(IMU_NOISE),
        "--scan-noise", str(SCAN_NOISE),
    ]  # fmt: skip


def sleep_until(t0_ns: int, t: float) -> None:
    time.sleep(max(0.0, (t0_ns + t * 1e9 - time.time_ns()) * 1e-9))


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Run:
    require_ros()
    root = tmp_path_factory.mktemp("ros1_run")
    path = root / "platoon.toml"
    path.write_text(config_text(), encoding="utf-8")
    config = load_config(path)
    n = config.n
    bag = root / "run.bag"
    with RosGraph(root) as ros:
        ros.world(world_args(config))
        ros.wait_topics({f"/robot{k}/odom" for k in range(1, n + 1)})
        names = ("cmd_vel", "odom", "imu", "scan", "truth")
        ros.record(bag, [f"/robot{k}/{t}" for k in range(1, n + 1) for t in names])
        bridges = [ros.bridge(path, i) for i in range(n)]
        ros.wait_topics({f"/robot{k}/cmd_vel" for k in range(1, n + 1)})
        with RosPlatform(path, bag=root / "platform") as platform:
            platform.start()
            t0_ns = platform.t0_ns
            sleep_until(t0_ns, T_KILL)
            platform.procs[KILLED].kill()
            kill_ns = time.time_ns()
            sleep_until(t0_ns, T_ESTOP)
            estop_ns = int(platform.backend.command("estop").stamp_ns)
            sleep_until(t0_ns, T_END)
            platform.stop()
        for b in bridges:
            ros.stop(b)
        logs = {name: ros.log(name) for name in ("world", *(f"bridge{i}" for i in range(n)))}
    return Run(config, path, bag, root / "platform", t0_ns, kill_ns, estop_ns, logs)


# --------------------------------------------------------------------------- the bag
TYPES = get_typestore(Stores.ROS1_NOETIC)


def messages(bag: Path, topic: str) -> list[tuple[int, object]]:
    """``(log time [ns, wall clock of rosbag], message)`` of one topic of a ROS 1 bag."""
    out = []
    with Reader(bag) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        for conn, stamp, data in reader.messages(connections=conns):
            out.append((stamp, TYPES.deserialize_ros1(data, conn.msgtype)))
    return out


def truth_gaps(run: Run) -> tuple[np.ndarray, np.ndarray]:
    """Platform time [s] and the true gaps (T, N) [m] of the world (NaN for the leader)."""
    n = run.config.n
    x: dict[int, dict[int, float]] = defaultdict(dict)  # ROS stamp [ns] -> robot -> x [m]
    for k in range(n):
        for _, m in messages(run.bag, f"/robot{k + 1}/truth"):
            st = m.header.stamp  # type: ignore[attr-defined]
            x[st.sec * 1_000_000_000 + st.nanosec][k] = m.pose.pose.position.x  # type: ignore[attr-defined]
    stamps = sorted(s for s, row in x.items() if len(row) == n)
    t = (np.array(stamps, dtype=np.int64) - run.t0_ns) * 1e-9
    lengths = [v.length for v in run.config.vehicles]
    gaps = np.full((len(stamps), n), math.nan)
    for r, s in enumerate(stamps):
        for i in range(1, n):
            gaps[r, i] = x[s][i - 1] - lengths[i - 1] - x[s][i]
    return t, gaps


def cmd_vel(run: Run, robot: int) -> list[tuple[int, float]]:
    """``(log time [ns], linear.x [m/s])`` of every cmd_vel robot ``robot`` (1-based) got."""
    return [(s, float(m.linear.x)) for s, m in messages(run.bag, f"/robot{robot}/cmd_vel")]  # type: ignore[attr-defined]


# --------------------------------------------------------------------------- tests
def test_gaps_follow_simulation(run: Run) -> None:
    """The robots' true gaps follow ``platoonlab.simulate`` of the same config.

    The simulator runs the same config (controller, topology, Δ, sensor noise) on the
    exact lag; the world is the speed-commanded robot, which is the same lag (eq.
    ``vehicel_model``, see test_world). Tolerance, before T_KILL: largest difference
    GAP_TOLERANCE = 0.12 m and RMS GAP_RMS_TOLERANCE = 0.05 m, against gap excursions of
    0.7 m. What the simulator does not have: the real loops' jitter and stalls of processes
    sharing two cores (measured here: 50 Hz periods of 22 ms +- 14 ms, stalls up to 160 ms,
    which the watchdog rightly answers with zero speed for a few ticks), the bus and ROS
    latency on top of the emulated Δ = 50 ms, and different noise draws. Measured on a
    loaded machine (load average 17): max 0.05-0.075 m, RMS 0.026-0.033 m. A wrong LIDAR
    offset (0.2 m on the regulated gap), a sign error or lost commands exceed it.
    """
    t, gaps = truth_gaps(run)
    sim = platoonlab.simulate(run.config)
    window = (t >= 0.0) & (t <= T_KILL)
    assert window.sum() > 100
    leader_travel = messages(run.bag, "/robot1/truth")[-1][1].pose.pose.position.x  # type: ignore[attr-defined]
    assert leader_travel > 2.0, "the platoon did not move: nothing was compared"
    worst, rms = {}, {}
    for i in range(1, run.config.n):
        diff = gaps[window, i] - np.interp(t[window], sim.t, sim.gap[:, i])
        worst[i] = float(np.max(np.abs(diff)))
        rms[i] = float(np.sqrt(np.mean(diff**2)))
    print("largest |true - simulated| gap [m]:", worst, "RMS:", rms)
    assert max(worst.values()) < GAP_TOLERANCE, worst
    assert max(rms.values()) < GAP_RMS_TOLERANCE, rms


def test_killed_vehicle_process_stops_its_robot_within_200ms(run: Run) -> None:
    """SIGKILL of vehicle 3's process: its bridge's watchdog sends zero speed within 0.2 s."""
    cmds = cmd_vel(run, KILLED + 1)
    before = [v for s, v in cmds if s < run.kill_ns]
    after = [(s, v) for s, v in cmds if s >= run.kill_ns]
    assert before, "no command reached the robot before its process died"
    assert before[-1] > 0.1, "the robot was not moving when its process died"
    first_zero = next(s for s, v in after if v == 0.0)
    latency = (first_zero - run.kill_ns) * 1e-9
    print(f"zero speed {latency * 1e3:.0f} ms after the SIGKILL")
    assert latency < WATCHDOG_DEADLINE
    assert all(v == 0.0 for s, v in after if s >= first_zero)
    assert "watchdog silent" in run.logs[f"bridge{KILLED}"]


def test_estop_zeroes_every_robot_at_once(run: Run) -> None:
    """GCS e-stop: each bridge sends zero at once (not after the vehicle's own braking)."""
    decel = run.config.runtime.estop_decel
    for k in range(1, KILLED + 1):
        cmds = cmd_vel(run, k)
        # The speed before: the newest 0.5 s (a loop stall may just have zeroed the newest).
        moving = max(v for s, v in cmds if run.estop_ns - 500_000_000 <= s < run.estop_ns)
        # The vehicle process brakes at estop_decel: its own v_ref reaches 0 only after this.
        own_stop = moving / decel
        first_zero = next(s for s, v in cmds if s >= run.estop_ns and v == 0.0)
        latency = (first_zero - run.estop_ns) * 1e-9
        print(
            f"robot{k}: zero {latency * 1e3:.0f} ms after the e-stop (own braking {own_stop:.2f} s)"
        )
        assert moving > 0.1
        assert latency < min(WATCHDOG_DEADLINE, 0.5 * own_stop)
        assert all(v == 0.0 for s, v in cmds if s >= first_zero)


def test_readings_carry_ros_time_and_our_clocks_apart(run: Run) -> None:
    """RobotReading keeps ROS stamps, bridge receive times and platform time as given."""
    from platoonlab.ros1 import wire

    wire.register()
    topic = f"/platoon/{run.config.runtime.platoon_id}/vehicle/1/robot"
    readings = [m.decode() for m in bags.read(run.platform_bag / "vehicle1", {topic})]
    started = [r for r in readings if r.t > 1.0]
    assert len(started) > 100
    for r in started:
        # Same host: ROS time is this wall clock, so the ROS stamp precedes our receipt.
        assert 0 <= r.odom_rx_ns - r.odom_ros_ns < 0.5e9
        assert r.odom_rx_ns <= r.stamp_ns
        # t is read from the platform clock just before the send stamp is taken.
        assert 0.0 <= (r.stamp_ns - run.t0_ns) * 1e-9 - r.t < 0.05
        assert r.gap == pytest.approx(r.range - 0.2)


def test_rosbag_record_is_read_by_compare(run: Run) -> None:
    """``platoonlab compare`` reads the ROS 1 bag that ROS's own ``rosbag record`` wrote."""
    from platoonlab.experiment.align import align
    from platoonlab.experiment.compare import compare
    from platoonlab.io.recording_reader import read_recording

    config = run.config
    rec = read_recording(run.bag, config.experiment, n=config.n)
    lengths = np.array([v.length for v in config.vehicles])
    result = compare(config, align(rec, config.experiment, lengths), source=str(run.bag))
    print(result)
    assert len(result.vehicles) == config.n
    assert result.experiment.t[-1] > T_KILL
    speeds = result.experiment.speed
    assert np.nanmax(speeds[:, 0]) == pytest.approx(0.5, abs=0.05)  # the leader's step
    # The leader replayed from its own cmd_vel through the same lag: the bag's time base,
    # odometry and command were read consistently (measured: 0.018 m).
    assert result.vehicles[0].rmse["position"] < 0.05
