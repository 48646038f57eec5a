"""Reading recorded runs: ROS 1 .bag, rosbag2 sqlite3 and MCAP (folder or file), CSV.

A small known recording is written with rosbags' own writers (io.recording_writer.write_bag, the
``ros`` preset's topics) and read back: every sample must come back to the nanosecond
stamp resolution of the bags. Damaged inputs must be one InputError line.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from platoonlab.config import ExperimentSection, SignalSection, V2VSection
from platoonlab.errors import InputError
from platoonlab.experiment.tracks import LinkTrack, Recording, Series, VehicleTrack
from platoonlab.io.recording_reader import read_recording
from platoonlab.io.recording_writer import BAG_FORMATS, write_bag

EPOCH = 1.7e9  # [s] a wall-clock epoch, as real bags carry


def _known(n: int = 3) -> Recording:
    t = EPOCH + np.arange(0.0, 4.0, 0.02)
    tracks = []
    for i in range(n):
        sig = {
            "p": Series.build(t, -2.0 * i + 0.5 * np.sin(t - EPOCH)),
            "v": Series.build(t, 0.5 * np.cos(t - EPOCH) + 0.01 * i),
            "a": Series.build(t[::2], -0.5 * np.sin(t[::2] - EPOCH)),
            "u": Series.build(t[::5], np.full(t[::5].size, 0.1 * i)),
        }
        if i > 0:
            sig["gap"] = Series.build(t, np.full(t.size, 1.5 + 0.1 * i))
        tracks.append(VehicleTrack(i, sig))
    seq = np.arange(1, 41)
    sent = EPOCH + 0.1 * seq
    links = {(j, j + 1): LinkTrack.build(j, j + 1, seq, sent, sent + 0.03) for j in range(n - 1)}
    return Recording(tuple(tracks), links, "speed")


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_bag_round_trip_keeps_every_sample(storage: str, tmp_path: Path) -> None:
    rec = _known()
    path = write_bag(rec, tmp_path / ("run.bag" if storage == "ros1" else "run"), storage)
    back = read_recording(path)
    assert back.n == rec.n
    assert back.command_kind == "speed"  # the ros preset: cmd_vel is a speed set-point
    for i in range(rec.n):
        for name, s in rec.vehicles[i].signals.items():
            got = back.require(i, name)
            np.testing.assert_allclose(got.t, s.t, atol=1e-6, rtol=0)
            np.testing.assert_allclose(got.y, s.y, atol=1e-12)
    assert set(back.links) == set(rec.links)
    for key, ln in rec.links.items():
        np.testing.assert_array_equal(back.links[key].seq, ln.seq)
        np.testing.assert_allclose(back.links[key].received - back.links[key].sent, 0.03, atol=1e-6)


@pytest.mark.parametrize("storage", ["sqlite3", "mcap"])
def test_rosbag2_storage_file_alone_is_read(storage: str, tmp_path: Path) -> None:
    path = write_bag(_known(2), tmp_path / "run", storage)
    (db,) = [p for p in path.iterdir() if p.suffix in (".db3", ".mcap")]
    assert read_recording(db).n == 2


def test_folder_of_one_ros1_bag_per_robot(tmp_path: Path) -> None:
    rec = _known(3)
    folder = tmp_path / "robots"
    folder.mkdir()
    for tr in rec.vehicles:
        links = {k: v for k, v in rec.links.items() if k[1] == tr.index}
        one = Recording((*rec.vehicles[: tr.index], tr), links, "speed")
        solo = Recording(
            tuple(
                VehicleTrack(x.index, x.signals if x.index == tr.index else {})
                for x in one.vehicles
            ),
            links,
            "speed",
        )
        write_bag(solo, folder / f"robot{tr.index + 1}.bag", "ros1")
    back = read_recording(folder)
    assert back.n == 3
    assert set(back.links) == {(0, 1), (1, 2)}
    np.testing.assert_allclose(back.require(2, "gap").y, 1.7)


def _odometry(store, stamp: float, x: float, v: float):  # type: ignore[no-untyped-def]
    t = store.types
    geo = "geometry_msgs/msg/"
    ns = round(stamp * 1e9)
    header = t["std_msgs/msg/Header"](
        stamp=t["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9), frame_id=""
    )
    vec = t[geo + "Vector3"]
    pose = t[geo + "Pose"](
        position=t[geo + "Point"](x=x, y=0.0, z=0.0),
        orientation=t[geo + "Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    twist = t[geo + "Twist"](linear=vec(x=v, y=0.0, z=0.0), angular=vec(x=0.0, y=0.0, z=0.0))
    return t["nav_msgs/msg/Odometry"](
        header=header,
        child_frame_id="",
        pose=t[geo + "PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=t[geo + "TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
    )


def test_out_of_order_messages_come_back_sorted(tmp_path: Path) -> None:
    # Messages logged in an order other than their stamps' (a late odometry message):
    # the header stamps decide, and the samples come back in time order.
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    rng = np.random.default_rng(1)
    stamps = EPOCH + 0.02 * np.arange(100)
    order = rng.permutation(100)
    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/robot1/odom", "nav_msgs/msg/Odometry", typestore=store)
        for log_k, k in enumerate(order):
            msg = _odometry(store, stamps[k], float(k), 0.1 * k)
            data = store.serialize_cdr(msg, "nav_msgs/msg/Odometry")
            w.write(conn, round((EPOCH + 0.02 * log_k) * 1e9), data)
    got = read_recording(tmp_path / "bag").require(0, "v")
    np.testing.assert_allclose(got.t, stamps, atol=1e-6, rtol=0)
    np.testing.assert_allclose(got.y, 0.1 * np.arange(100))


def test_csv_recording_with_links(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text("t,vehicle,p,v,a,u,gap\n0.0,0,0,1,0,0,\n0.1,0,0.1,1,,0,\n0.0,1,-3,1,0,0,2.0\n")
    (tmp_path / "run_links.csv").write_text(
        "sender,receiver,seq,sent,received\n0,1,1,0.0,0.04\n0,1,3,0.2,0.25\n"
    )
    rec = read_recording(path)
    assert rec.n == 2
    assert len(rec.require(0, "a")) == 1  # the empty cell is a missing sample
    assert rec.signal(0, "gap") is None
    np.testing.assert_array_equal(rec.links[(0, 1)].seq, [1, 3])


def test_csv_bad_cell_names_line_and_column(tmp_path: Path) -> None:
    path = tmp_path / "run.csv"
    path.write_text("t,vehicle,v\n0.0,0,1\n0.1,0,fast\n")
    with pytest.raises(InputError, match=r"run.csv:3: v must be a number, got 'fast'"):
        read_recording(path)


def test_topic_map_naming_a_missing_topic_is_one_clear_line(tmp_path: Path) -> None:
    path = write_bag(_known(2), tmp_path / "run", "mcap")
    section = ExperimentSection(
        speed=SignalSection(topic="{ns}/wheel_odom", field="twist.twist.linear.x")
    )
    with pytest.raises(InputError, match=r"experiment.speed.topic: no topic '/robot1/wheel_odom'"):
        read_recording(path, section)
    v2v = ExperimentSection(v2v=V2VSection(topic="{ns}/beacons/{sender}"))
    with pytest.raises(InputError, match=r"experiment.v2v.topic: no topic matching"):
        read_recording(path, v2v)


def test_missing_field_is_one_clear_line(tmp_path: Path) -> None:
    path = write_bag(_known(2), tmp_path / "run", "mcap")
    section = ExperimentSection(speed=SignalSection(topic="{ns}/odom", field="twist.linear.x"))
    with pytest.raises(InputError, match=r"nav_msgs/msg/Odometry has no field 'twist.linear.x'"):
        read_recording(path, section)


def _truncate(path: Path, keep: float) -> None:
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])


@pytest.mark.parametrize("storage", BAG_FORMATS)
@pytest.mark.parametrize("damage", ["truncated", "garbage"])
def test_corrupt_or_truncated_bag_is_one_input_error(
    storage: str, damage: str, tmp_path: Path
) -> None:
    path = write_bag(_known(2), tmp_path / ("run.bag" if storage == "ros1" else "run"), storage)
    target = (
        path if path.is_file() else next(p for p in path.iterdir() if p.suffix in (".db3", ".mcap"))
    )
    if damage == "truncated":
        _truncate(target, 0.6)
    else:
        data = bytearray(target.read_bytes())
        data[len(data) // 3 : len(data) // 3 + 4096] = b"\xa5" * 4096
        target.write_bytes(bytes(data))
    with pytest.raises(InputError) as info:
        read_recording(path)
    assert "\n" not in str(info.value)
    assert str(path) in str(info.value) or str(target) in str(info.value)


def test_cli_corrupt_bag_exits_2_with_one_line(tmp_path: Path) -> None:
    path = write_bag(_known(2), tmp_path / "run.bag", "ros1")
    _truncate(path, 0.5)
    proc = subprocess.run(
        [sys.executable, "-m", "platoonlab", "identify", str(path)],
        check=False,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("platoonlab: ")
    assert "run.bag" in lines[0]


def test_not_a_recording(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such recording"):
        read_recording(tmp_path / "nothing.bag")
    (tmp_path / "notes.txt").write_text("x")
    with pytest.raises(InputError, match="not a recording"):
        read_recording(tmp_path / "notes.txt")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(InputError, match="not a recording"):
        read_recording(empty)
