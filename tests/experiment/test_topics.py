"""Topic presets: a typical ROS robot, and the per-process bags of ``platoonlab launch``.

The platoonlab layout is written here exactly as the runtime records it (io/bags.py
SegmentedWriter, platoonlab_msgs CDR, topics ``/platoon/<id>/vehicle/<i>/<topic>``, one
folder per process; a vehicle records what it sends at the send stamp and what it
receives at the receive stamp, wall clock), with platform time ``t = (wall - t0) * 2``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoonlab.config import ExperimentSection, SignalSection
from platoonlab.errors import ConfigError
from platoonlab.experiment.topics import count_vehicles, detect_preset, resolve
from platoonlab.io import msgs
from platoonlab.io.bags import SegmentedWriter
from platoonlab.io.recording_reader import read_recording

WALL0 = 1_765_000_000.0  # [s] wall clock at platform time 0
SCALE = 2.0  # platform time runs twice as fast as the wall clock
WIRE = 0.004  # [s, wall] transport delay of every beacon
PID = "lab"


def _wall_ns(t: float) -> int:
    return round((WALL0 + t / SCALE) * 1e9)


def _launch_like(root: Path, n: int = 3, duration: float = 6.0) -> None:
    """Vehicles moving at 1 m/s, 10 Hz commands and beacons; beacon 7 of vehicle 0 lost."""
    for i in range(n):
        with SegmentedWriter(root / f"vehicle{i}", segment=1e9) as w:
            for k, t in enumerate(np.arange(0.0, duration, 0.1)):
                stamp = _wall_ns(t)
                p = t - 3.0 * i
                cmd = msgs.make(
                    "ControlCommand", vehicle=i, seq=k + 1, stamp_ns=stamp, t=t, u=0.1 * i,
                    u_applied=0.1 * i, v_ref=1.0, p_est=p, v_est=1.0, a_est=0.0,
                    gap=2.0 if i else float("nan"), spacing_error=0.0, mode=2, period=0.1,
                )  # fmt: skip
                topic = f"/platoon/{PID}/vehicle/{i}"
                w.write(f"{topic}/cmd", "ControlCommand", msgs.encode(cmd), stamp)
                state = msgs.make(
                    "VehicleState", vehicle=i, seq=k + 1, stamp_ns=stamp, t=t, p=p, v=1.0,
                    a=0.0, u=0.1 * i, gap=float("nan"), mode=2,
                )  # fmt: skip
                w.write(f"{topic}/state", "VehicleState", msgs.encode(state), stamp)
                # what this vehicle received from the ones ahead
                for j in range(i):
                    if j == 0 and k == 6:
                        continue
                    beacon = msgs.make(
                        "VehicleState", vehicle=j, seq=k + 1, stamp_ns=stamp, t=t,
                        p=t - 3.0 * j, v=1.0, a=0.0, u=0.0, gap=float("nan"), mode=2,
                    )  # fmt: skip
                    rx = stamp + round(WIRE * 1e9)
                    w.write(
                        f"/platoon/{PID}/vehicle/{j}/state", "VehicleState",
                        msgs.encode(beacon), rx,
                    )  # fmt: skip


@pytest.fixture(scope="module")
def launch_bag(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("launch") / "bag"
    _launch_like(root)
    return root


def test_launch_layout_is_detected_and_counted(launch_bag: Path) -> None:
    rec = read_recording(launch_bag)
    assert rec.n == 3
    assert rec.command_kind == "acceleration"
    np.testing.assert_allclose(rec.require(2, "p").y[:3], [-6.0, -5.9, -5.8])
    np.testing.assert_allclose(rec.require(1, "gap").y, 2.0)
    assert rec.signal(0, "gap") is None  # NaN readings are missing samples


def test_launch_links_are_what_each_receiver_recorded_in_platform_time(launch_bag: Path) -> None:
    rec = read_recording(launch_bag)
    assert set(rec.links) == {(0, 1), (0, 2), (1, 2)}
    for ln in rec.links.values():
        # wall-clock delay 4 ms = 8 ms of platform time (time_scale 2)
        np.testing.assert_allclose(ln.received - ln.sent, WIRE * SCALE, atol=1e-6)
    assert 7 not in rec.links[(0, 1)].seq
    assert len(rec.links[(1, 2)]) == 60


def test_ros_preset_topics_and_namespaces() -> None:
    topics = {
        "/robot1/odom": "nav_msgs/msg/Odometry",
        "/robot2/odom": "nav_msgs/msg/Odometry",
        "/robot2/scan": "sensor_msgs/msg/LaserScan",
        "/robot2/cmd_vel": "geometry_msgs/msg/Twist",
    }
    sec = ExperimentSection()
    assert detect_preset(sec, topics) == "ros"
    assert count_vehicles(sec, topics) == 2
    tmap = resolve(sec, 2, topics)
    assert tmap.signals[1]["gap"].topic == "/robot2/scan"
    assert tmap.signals[1]["gap"].field == "forward"
    assert "a" not in tmap.signals[1]  # no imu: not recorded, not an error
    assert tmap.command_kind == "speed"
    named = ExperimentSection(
        namespaces=("/lead", "/f1"),
        speed=SignalSection(topic="{ns}/odom", field="twist.twist.linear.x"),
    )
    with pytest.raises(ConfigError, match=r"experiment\.namespaces: needs 3 entries"):
        resolve(named, 3, topics)


def test_laser_scan_forward_beam() -> None:
    from platoonlab.io.recording_reader import extract

    store = msgs.typestore()
    ranges = np.full(360, 10.0, dtype=np.float32)
    ranges[0] = 1.25  # straight ahead (angle 0)
    ranges[180] = 0.5  # behind: not the range to the predecessor
    scan = store.types["sensor_msgs/msg/LaserScan"](
        header=store.types["std_msgs/msg/Header"](
            stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""
        ),
        angle_min=0.0, angle_max=2 * np.pi, angle_increment=np.deg2rad(1.0), time_increment=0.0,
        scan_time=0.1, range_min=0.1, range_max=12.0, ranges=ranges,
        intensities=np.zeros(0, dtype=np.float32),
    )  # fmt: skip
    assert extract(scan, "forward", "/robot2/scan") == pytest.approx(1.25)
