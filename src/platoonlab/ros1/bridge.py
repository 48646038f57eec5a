"""``platoonlab-ros1-bridge``: one robot's ROS 1 topics on our bus, with a safety watchdog.

One bridge per robot, next to the robot's ROS master (``ROS_MASTER_URI``)::

    platoonlab-ros1-bridge CONFIG --vehicle I [--connect tcp/HOST:PORT ...]
    python -m platoonlab.ros1.bridge CONFIG --vehicle I      # the same

ROS side (names from ``[ros1]``, :mod:`~platoonlab.ros1.settings`): subscribes ``odom``
(``nav_msgs/Odometry``), ``imu`` (``sensor_msgs/Imu``) and ``scan``
(``sensor_msgs/LaserScan``), publishes ``cmd_vel`` (``geometry_msgs/Twist``, ``linear.x`` =
the low-level loop's speed reference, everything else 0).

Bus side (Zenoh, signed like every message of ours; :mod:`~platoonlab.ros1.wire`): receives
``vehicle/<i>/actuate`` from the vehicle process and ``gcs/command``; sends
``vehicle/<i>/robot`` (a ``RobotReading``) on every ``/odom``. It connects to
``[runtime] vehicle_listen[i]`` and ``gcs_listen`` (and ``connect``) unless ``--connect``
names endpoints.

Clocks: ROS header stamps are copied into ``*_ros_ns`` fields as they are; our stamps are
the wall clock (``stamp_ns``, ``*_rx_ns``) and platform time ``t`` from the GCS START; the
watchdog runs on the monotonic clock. None is ever converted into another.

Safety (:mod:`~platoonlab.ros1.watchdog`): zero speed when no ``actuate`` arrived for
``[ros1] watchdog_timeout`` (vehicle process dead or bus down), re-sent every
``1 / [ros1] rate``; zero at once on a GCS ESTOP for this vehicle (latched until the START
of a new run); zero on exit.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from platoonlab.config import Config, load_config
from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.io import msgs
from platoonlab.ros1 import convert, rosenv, settings, wire
from platoonlab.ros1.adapter import check_time_scale
from platoonlab.ros1.watchdog import State, Watchdog
from platoonlab.runtime import keys
from platoonlab.runtime.auth import resolve_key
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock, wall_ns

NAN = math.nan
ESTOP = msgs.constant("GcsCommand", "ESTOP")
START = msgs.constant("GcsCommand", "START")


@dataclass
class RobotState:
    """The newest of each ROS input, already converted (pure; updated by the callbacks)."""

    odom_ros_ns: int = 0
    odom_rx_ns: int = 0
    odom_p: float = 0.0  # [m] along the line
    odom_v: float = 0.0  # [m/s]
    imu_ros_ns: int = 0
    imu_a: float = NAN  # [m/s^2]
    scan_ros_ns: int = 0
    scan_rx_ns: int = 0
    range: float = NAN  # [m]


def endpoints(config: Config, index: int, connect: Sequence[str]) -> list[str]:
    """Where the bridge of vehicle ``index`` connects: ``connect``, else ``[runtime]``."""
    if connect:
        return list(connect)
    rt = config.runtime
    found = []
    if rt.vehicle_listen is not None:
        if len(rt.vehicle_listen) != config.n:
            raise ConfigError(
                f"runtime.vehicle_listen: needs {config.n} endpoints, got {len(rt.vehicle_listen)}"
            )
        found.append(rt.vehicle_listen[index])
    if rt.gcs_listen is not None:
        found.append(rt.gcs_listen)
    if not found:
        raise ConfigError(
            "runtime.vehicle_listen: the bridge must know the vehicle process's endpoint"
            " (set runtime.vehicle_listen and runtime.gcs_listen, or pass --connect)"
        )
    return [*found, *rt.connect]


class Bridge:
    """The bridge of one robot: ROS callbacks, bus handlers and the watchdog thread."""

    def __init__(self, config: Config, robot: settings.RobotSettings, bus: Bus, rospy: Any) -> None:
        Twist, Odometry, Imu, LaserScan = rosenv.message_types()

        wire.register()
        self.config = config
        self.robot = robot
        self.i = robot.index
        self.bus = bus
        self.rospy = rospy
        self.pid = config.runtime.platoon_id
        self.allow_reverse = config.vehicles[self.i].allow_reverse
        self.clock = PlatformClock(scale=config.runtime.time_scale)
        self.state = RobotState()
        self.line = convert.LineFrame()
        self.watchdog = Watchdog(robot.watchdog_timeout)
        self._lock = threading.Lock()
        self._twist_cls = Twist
        self._sent = NAN  # speed last published on cmd_vel [m/s]
        self._last_state: State | None = None
        self.cmd_pub = rospy.Publisher(robot.cmd_vel, Twist, queue_size=1, tcp_nodelay=True)
        self.key_robot = wire.key(self.pid, self.i, wire.ROBOT)
        bus.subscribe(wire.key(self.pid, self.i, wire.ACTUATE), self._actuate)
        bus.subscribe(keys.gcs_command(self.pid), self._gcs)
        self._closed = False
        self._subs = [
            rospy.Subscriber(robot.odom, Odometry, self._odom, queue_size=5, tcp_nodelay=True),
            rospy.Subscriber(robot.imu, Imu, self._imu, queue_size=5, tcp_nodelay=True),
            rospy.Subscriber(robot.scan, LaserScan, self._scan, queue_size=2, tcp_nodelay=True),
        ]

    # ------------------------------------------------------------------ cmd_vel
    def _publish(self, speed: float) -> None:
        twist = self._twist_cls()
        twist.linear.x = speed
        self.cmd_pub.publish(twist)
        self._sent = speed

    def _apply(self, now: float) -> None:
        """Publish what the watchdog allows now (call with the lock held)."""
        speed, st = self.watchdog.output(now)
        if st is not self._last_state:
            print(
                f"ros1 bridge {self.i}: watchdog {st.name.lower()} at t = {self.clock.now():.3f} s",
                file=sys.stderr,
                flush=True,
            )
            self._last_state = st
        self._publish(speed)

    def _actuate(self, rec: Received) -> None:
        m = rec.msg
        if rec.vehicle != self.i or int(m.vehicle) != self.i:
            return
        speed = convert.twist_speed(float(m.v_ref), self.robot.max_speed, self.allow_reverse)
        with self._lock:
            if self._closed:
                return
            now = time.monotonic()
            self.watchdog.command(now, speed)
            self._apply(now)

    def _gcs(self, rec: Received) -> None:
        m = rec.msg
        if int(m.target) not in (-1, self.i):
            return
        cmd = int(m.command)
        with self._lock:
            if self._closed:
                return
            if cmd == ESTOP:
                self.watchdog.estop()
                self._apply(time.monotonic())
            elif cmd == START and self.clock.t0_ns != int(m.t0_ns):
                self.clock.start(int(m.t0_ns))
                self.watchdog.release()

    def tick(self) -> None:
        """The watchdog's periodic check: re-send zero while not ACTIVE."""
        with self._lock:
            now = time.monotonic()
            if self.watchdog.state(now) is not State.ACTIVE:
                self._apply(now)

    def run(self, stop: threading.Event) -> None:
        """Check the watchdog every ``1 / rate`` until ``stop``, then send zero speed."""
        period = 1.0 / self.robot.rate
        next_t = time.monotonic()
        while not stop.is_set():
            self.tick()
            next_t += period
            stop.wait(max(0.0, next_t - time.monotonic()))
        with self._lock:
            self._closed = True  # nothing may move the robot any more
            print(f"ros1 bridge {self.i}: stopping, zero speed", file=sys.stderr, flush=True)
            for sub in self._subs:
                sub.unregister()
            for _ in range(3):
                self._publish(0.0)
                time.sleep(0.02)

    # ------------------------------------------------------------------ ROS inputs
    def _odom(self, msg: Any) -> None:
        rx = wall_ns()
        pose = msg.pose.pose
        q = pose.orientation
        p = self.line.progress(pose.position.x, pose.position.y, convert.yaw(q.x, q.y, q.z, q.w))
        s = self.state
        s.odom_ros_ns = convert.stamp_ns(msg.header.stamp.secs, msg.header.stamp.nsecs)
        s.odom_rx_ns = rx
        s.odom_p = p
        s.odom_v = float(msg.twist.twist.linear.x)
        self._send_reading()

    def _imu(self, msg: Any) -> None:
        self.state.imu_ros_ns = convert.stamp_ns(msg.header.stamp.secs, msg.header.stamp.nsecs)
        self.state.imu_a = float(msg.linear_acceleration.x)

    def _scan(self, msg: Any) -> None:
        r = self.robot
        s = self.state
        s.scan_rx_ns = wall_ns()
        s.scan_ros_ns = convert.stamp_ns(msg.header.stamp.secs, msg.header.stamp.nsecs)
        s.range = convert.front_range(
            msg.angle_min,
            msg.angle_increment,
            msg.ranges,
            msg.range_min,
            msg.range_max,
            r.scan_center,
            r.scan_width,
            r.scan_reduce,
        )

    def _send_reading(self) -> None:
        s = self.state
        with self._lock:  # held while sending: the bus never closes under a send
            if self._closed:
                return
            self.bus.send(
                self.key_robot,
                wire.READING,
                vehicle=self.i,
                t=self.clock.now(),
                odom_ros_ns=s.odom_ros_ns,
                odom_rx_ns=s.odom_rx_ns,
                odom_p=s.odom_p,
                odom_v=s.odom_v,
                imu_ros_ns=s.imu_ros_ns,
                imu_a=s.imu_a,
                scan_ros_ns=s.scan_ros_ns,
                scan_rx_ns=s.scan_rx_ns,
                range=s.range,
                gap=s.range - self.robot.lidar_offset,
                cmd_v=self._sent if math.isfinite(self._sent) else 0.0,
                watchdog=int(self.watchdog.state(time.monotonic())),
            )


def main(
    config_path: str,
    index: int,
    *,
    connect: Sequence[str] = (),
    listen: Sequence[str] = (),
    stop: threading.Event | None = None,
) -> int:
    """Run the bridge of vehicle ``index`` until SIGINT/SIGTERM (or ``stop``)."""
    config = load_config(config_path)
    check_time_scale(config)
    robot = settings.robot(config.ros1, index, config.n)
    rt = config.runtime
    key = resolve_key(rt.key, rt.key_env)
    peers = endpoints(config, index, connect)
    rospy = rosenv.import_rospy()
    stop = stop or threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    rospy.init_node(f"platoonlab_bridge_{index}", anonymous=False, disable_signals=True)
    try:
        with Bus(
            list(listen), peers, key, multicast=rt.multicast_scouting, vehicles=config.n
        ) as bus:
            bridge = Bridge(config, robot, bus, rospy)
            print(
                f"ros1 bridge {index}: {robot.namespace} <-> {', '.join(peers)}",
                file=sys.stderr,
                flush=True,
            )
            bridge.run(stop)
    finally:
        rospy.signal_shutdown("platoonlab bridge stopped")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="platoonlab-ros1-bridge",
        description="Connect one ROS 1 robot (cmd_vel, odom, imu, scan) to a platoonlab"
        " vehicle process over the Zenoh bus, with a safety watchdog.",
    )
    parser.add_argument("config", help="the platoon config (TOML, with an optional [ros1])")
    parser.add_argument("--vehicle", type=int, required=True, help="vehicle index (0 = leader)")
    parser.add_argument(
        "--connect", action="append", default=[], help="Zenoh endpoint to connect to (repeat)"
    )
    parser.add_argument(
        "--listen", action="append", default=[], help="Zenoh endpoint to listen on (repeat)"
    )
    return parser


def cli(argv: Sequence[str] | None = None) -> int:
    """The console script: one line on stderr and status 2 for a bad input."""
    args = build_parser().parse_args(argv)
    try:
        return main(args.config, args.vehicle, connect=args.connect, listen=args.listen)
    except PlatoonlabError as exc:
        print(f"platoonlab-ros1-bridge: {exc}", file=sys.stderr)
        return exc.exit_code


if __name__ == "__main__":
    sys.exit(cli())
