"""Write a :class:`~platoonlab.experiment.tracks.Recording` as a bag a typical ROS robot
records (the ``ros`` preset of :mod:`platoonlab.experiment.topics`): a ROS 1 ``.bag`` or a
rosbag2 bag (sqlite3 or MCAP), readable by ``ros2 bag``, Foxglove, rosbags and
:func:`platoonlab.io.recording_reader.read_recording`.

The tests' synthetic experiments are written with it, so reading is tested on bags made
by rosbags' own writers.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

from platoonlab.errors import InputError
from platoonlab.experiment.tracks import Recording
from platoonlab.modes import VehicleMode

BAG_FORMATS = ("ros1", "sqlite3", "mcap")
"""Storage formats of :func:`write_bag`."""


def write_bag(
    recording: Recording, path: str | Path, storage: str = "mcap", namespace: str = "/robot{k}"
) -> Path:
    """Write ``recording`` as a bag a typical ROS robot would record (the ``ros`` preset).

    Per vehicle ``ns = namespace.format(i=i, k=i + 1)``: ``{ns}/odom`` nav_msgs/Odometry
    (p, v at the speed's stamps), ``{ns}/imu`` sensor_msgs/Imu (a), ``{ns}/cmd_vel``
    geometry_msgs/Twist (u; log time only), ``{ns}/range`` sensor_msgs/Range (gap). V2V
    links: ROS 1 ``{ns}/v2v/{sender}`` geometry_msgs/PointStamped (header seq, send stamp); rosbag2
    ``{ns}/v2v`` platoonlab_msgs/VehicleState (vehicle, seq, stamp_ns). Log time of a sample
    is its stamp; of a V2V message its receive stamp. ``storage``: one of :data:`BAG_FORMATS`.
    """
    if storage not in BAG_FORMATS:
        raise InputError(f"storage: must be one of {', '.join(BAG_FORMATS)}, got {storage!r}")
    out = Path(path)
    if out.exists():
        raise InputError(f"{out}: exists already, not overwriting")
    ros1 = storage == "ros1"
    entries = sorted(_bag_entries(recording, namespace, ros1), key=lambda e: e[2])
    if ros1:
        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.typesys import Stores, get_typestore

        store = get_typestore(Stores.ROS1_NOETIC)
        w1 = Writer1(out)
        with w1:
            conns1: dict[str, Any] = {}
            for topic, msgtype, stamp_ns, msg in entries:
                if topic not in conns1:
                    conns1[topic] = w1.add_connection(topic, msgtype, typestore=store)
                w1.write(conns1[topic], stamp_ns, store.serialize_ros1(msg, msgtype))
        return out
    from rosbags.rosbag2 import StoragePlugin
    from rosbags.rosbag2 import Writer as Writer2

    from platoonlab.io import msgs

    store2 = msgs.typestore()
    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    w2 = Writer2(out, version=9, storage_plugin=plugin)
    with w2:
        conns2: dict[str, Any] = {}
        for topic, msgtype, stamp_ns, msg in entries:
            if topic not in conns2:
                conns2[topic] = w2.add_connection(topic, msgtype, typestore=store2)
            w2.write(conns2[topic], stamp_ns, store2.serialize_cdr(msg, msgtype))
    return out


def _bag_entries(rec: Recording, namespace: str, ros1: bool) -> Iterator[tuple[str, str, int, Any]]:
    """(topic, msgtype, log time [ns], message object) of every message to write."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC) if ros1 else None
    if store is None:
        from platoonlab.io import msgs

        store = msgs.typestore()
    T = store.types
    std = "std_msgs/msg/"
    geo = "geometry_msgs/msg/"
    seq = [0]

    def time(t: float) -> Any:
        ns = round(t * 1e9)
        return T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def header(t: float) -> Any:
        seq[0] += 1
        if ros1:
            return T[std + "Header"](seq=seq[0], stamp=time(t), frame_id="")
        return T[std + "Header"](stamp=time(t), frame_id="")

    def vec(x: float = 0.0) -> Any:
        return T[geo + "Vector3"](x=x, y=0.0, z=0.0)

    quat = T[geo + "Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
    cov = np.zeros(36)
    cov9 = np.zeros(9)
    for tr in rec.vehicles:
        ns = namespace.format(i=tr.index, k=tr.index + 1)
        v, p_ = tr.get("v"), tr.get("p")
        base = v if v is not None else p_
        if base is not None:
            pv = np.interp(base.t, p_.t, p_.y) if p_ is not None else np.zeros(len(base))
            vv = np.interp(base.t, v.t, v.y) if v is not None else np.zeros(len(base))
            for t, px, vx in zip(base.t, pv, vv, strict=True):
                pose = T[geo + "Pose"](
                    position=T[geo + "Point"](x=float(px), y=0.0, z=0.0), orientation=quat
                )
                msg = T["nav_msgs/msg/Odometry"](
                    header=header(t),
                    child_frame_id="base_link",
                    pose=T[geo + "PoseWithCovariance"](pose=pose, covariance=cov),
                    twist=T[geo + "TwistWithCovariance"](
                        twist=T[geo + "Twist"](linear=vec(float(vx)), angular=vec()),
                        covariance=cov,
                    ),
                )
                yield f"{ns}/odom", "nav_msgs/msg/Odometry", _ns(t), msg
        if (a := tr.get("a")) is not None:
            for t, ax in zip(a.t, a.y, strict=True):
                msg = T["sensor_msgs/msg/Imu"](
                    header=header(t),
                    orientation=quat,
                    orientation_covariance=cov9,
                    angular_velocity=vec(),
                    angular_velocity_covariance=cov9,
                    linear_acceleration=vec(float(ax)),
                    linear_acceleration_covariance=cov9,
                )
                yield f"{ns}/imu", "sensor_msgs/msg/Imu", _ns(t), msg
        if (u := tr.get("u")) is not None:
            for t, ux in zip(u.t, u.y, strict=True):
                msg = T[geo + "Twist"](linear=vec(float(ux)), angular=vec())
                yield f"{ns}/cmd_vel", geo + "Twist", _ns(t), msg
        if (g := tr.get("gap")) is not None:
            for t, gx in zip(g.t, g.y, strict=True):
                msg = T["sensor_msgs/msg/Range"](
                    header=header(t),
                    radiation_type=1,
                    field_of_view=0.05,
                    min_range=0.0,
                    max_range=100.0,
                    range=float(gx),
                )
                yield f"{ns}/range", "sensor_msgs/msg/Range", _ns(t), msg
    for (j, i), link in rec.links.items():
        ns = namespace.format(i=i, k=i + 1)
        for s, tx, rx in zip(link.seq, link.sent, link.received, strict=True):
            if ros1:
                hdr = T[std + "Header"](seq=int(s), stamp=time(tx), frame_id=str(j))
                msg = T[geo + "PointStamped"](
                    header=hdr, point=T[geo + "Point"](x=0.0, y=0.0, z=0.0)
                )
                yield f"{ns}/v2v/{j}", geo + "PointStamped", _ns(rx), msg
            else:
                msg = T["platoonlab_msgs/msg/VehicleState"](
                    vehicle=j,
                    seq=int(s),
                    stamp_ns=_ns(tx),
                    t=float(tx),
                    p=0.0,
                    v=0.0,
                    a=0.0,
                    u=0.0,
                    gap=float("nan"),
                    mode=VehicleMode.IDLE,
                    lane=0,
                )
                yield f"{ns}/v2v", "platoonlab_msgs/msg/VehicleState", _ns(rx), msg


def _ns(t: float) -> int:
    return round(t * 1e9)
