"""Writing a recording as a bag (io/recording_writer.py), checked with rosbags' own reader.

The reading side, and the round trip through it, is tests/io/test_recording_reader.py.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from platoonlab.errors import InputError
from platoonlab.experiment.tracks import LinkTrack, Recording, Series, VehicleTrack
from platoonlab.io import msgs
from platoonlab.io.recording_writer import BAG_FORMATS, write_bag


def _two() -> Recording:
    """Two vehicles, 10 samples of p, v, a, u and the follower's range, and 4 V2V messages."""
    t = 100.0 + 0.1 * np.arange(10)
    tracks = tuple(
        VehicleTrack(i, {name: Series.build(t, t - 100.0 + i) for name in ("p", "v", "a", "u")})
        for i in range(2)
    )
    follower = VehicleTrack(1, {**tracks[1].signals, "gap": Series.build(t, np.full(10, 2.0))})
    seq = np.arange(1, 5)
    link = LinkTrack.build(0, 1, seq, 100.0 + 0.2 * seq, 100.03 + 0.2 * seq)
    return Recording((tracks[0], follower), {(0, 1): link}, "speed")


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_the_bag_has_the_ros_presets_topics_and_every_message(storage: str, tmp_path: Path) -> None:
    path = write_bag(_two(), tmp_path / ("run.bag" if storage == "ros1" else "run"), storage)
    v2v = "/robot2/v2v/0" if storage == "ros1" else "/robot2/v2v"
    want = {
        "/robot1/odom": 10,
        "/robot1/imu": 10,
        "/robot1/cmd_vel": 10,
        "/robot2/odom": 10,
        "/robot2/imu": 10,
        "/robot2/cmd_vel": 10,
        "/robot2/range": 10,
        v2v: 4,
    }
    store = None if storage == "ros1" else msgs.typestore()
    with AnyReader([path], default_typestore=store) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts == want
        (odom,) = [c for c in reader.connections if c.topic == "/robot2/odom"]
        stamps, speeds = [], []
        for _conn, stamp_ns, raw in reader.messages(connections=[odom]):
            msg: Any = reader.deserialize(raw, odom.msgtype)
            stamps.append(stamp_ns)
            speeds.append(msg.twist.twist.linear.x)
    # log time = the sample's stamp [ns]; the speed as recorded
    assert stamps == [round((100.0 + 0.1 * k) * 1e9) for k in range(10)]
    np.testing.assert_allclose(speeds, 0.1 * np.arange(10) + 1.0, atol=1e-12)


def test_write_bag_never_overwrites(tmp_path: Path) -> None:
    path = write_bag(_two(), tmp_path / "run", "mcap")
    before = sorted(p.name for p in path.rglob("*"))
    with pytest.raises(InputError, match="exists already"):
        write_bag(_two(), path, "mcap")
    assert sorted(p.name for p in path.rglob("*")) == before


def test_an_unknown_storage_is_one_input_error(tmp_path: Path) -> None:
    with pytest.raises(
        InputError, match=r"^storage: must be one of ros1, sqlite3, mcap, got 'zip'$"
    ):
        write_bag(_two(), tmp_path / "run", "zip")
    assert list(tmp_path.iterdir()) == []
