"""A ROS 1 world for tests: N Magni-like robots on a line under ``/robot1`` ... ``/robotN``.

Runs with the robot's own Python (stdlib + rospy only, Python 3.8 compatible, imports
nothing of platoonlab) as a plain script::

    python3 world.py --robots 4 --positions 0,-0.6,-1.2,-1.8 --tau 0.9

Each robot is a differential drive whose two wheel speeds follow their set-points from
``cmd_vel`` (``v`` = ``linear.x``, ``w`` = ``angular.z``; ``v_l,r = v -/+ w b / 2``) with a
first-order lag ``tau v_w' + v_w = v_w*``, integrated exactly between steps; on the line
(``w = 0``) the longitudinal speed obeys ``tau v' + v = v_ref``, which is eq.
``vehicel_model`` (``tau a' + a = u``) for ``v_ref`` integrating ``u``. It publishes, in its
namespace:

- ``odom`` (``nav_msgs/Odometry``, ``--odom-rate``): pose from the robot's start (as wheel
  odometry does), ``twist.linear.x`` with white noise ``--odom-noise`` [m/s];
- ``imu`` (``sensor_msgs/Imu``, ``--odom-rate``): ``linear_acceleration.x`` with white noise
  ``--imu-noise`` [m/s^2];
- ``scan`` (``sensor_msgs/LaserScan``, ``--scan-rate``, 360 rays from -pi): the rays that hit
  the flat rear face (``--width`` wide) of the robot ahead return its distance from the
  LIDAR (mounted ``--lidar-offset`` behind the front) plus noise ``--scan-noise``; others
  return ``inf`` (REP 117);
- ``truth`` (``nav_msgs/Odometry``): the true position of the front bumper on the world's
  line (``pose.position.x``), speed and, in ``twist.angular.x``, acceleration -- for tests.

Every header stamp is ROS time (``rospy.Time.now()``); the world never reads our clocks.
"""

from __future__ import annotations

import argparse
import importlib
import math
import random
import sys
import threading
from collections.abc import Sequence
from typing import Any

TRACK = 0.33  # wheel separation of a Magni [m]
WIDTH = 0.4  # width of a Magni's rear face [m]
RAYS = 360
RANGE_MIN = 0.15  # [m]
RANGE_MAX = 12.0  # [m]


def lag_step(v: float, target: float, tau: float, dt: float) -> tuple[float, float]:
    """Exact first-order lag over ``dt`` [s]: new speed [m/s] and distance covered [m].

    ``v(t) = target + (v - target) e^(-t / tau)``, integrated for the distance.
    """
    e = math.exp(-dt / tau)
    return target + (v - target) * e, target * dt + (v - target) * tau * (1.0 - e)


class Robot:
    """One differential-drive robot on the world's line (front bumper at ``x``)."""

    def __init__(self, x: float, tau: float, length: float, track: float = TRACK) -> None:
        self.x0 = x
        self.x = x  # front bumper, world frame [m]
        self.y = 0.0  # [m]
        self.heading = 0.0  # [rad]
        self.vl = 0.0  # wheel speeds [m/s]
        self.vr = 0.0
        self.tau = tau  # [s]
        self.length = length  # [m]
        self.track = track  # [m]
        self.cmd_v = 0.0  # set-points from cmd_vel
        self.cmd_w = 0.0

    @property
    def v(self) -> float:
        """Longitudinal speed [m/s]."""
        return 0.5 * (self.vl + self.vr)

    @property
    def a(self) -> float:
        """Longitudinal acceleration [m/s^2] (the lag's derivative, exact)."""
        return (self.cmd_v - self.v) / self.tau

    def step(self, dt: float) -> None:
        """Advance ``dt`` [s] with the current set-points (held over the step)."""
        half = 0.5 * self.cmd_w * self.track
        self.vl, sl = lag_step(self.vl, self.cmd_v - half, self.tau, dt)
        self.vr, sr = lag_step(self.vr, self.cmd_v + half, self.tau, dt)
        ds = 0.5 * (sl + sr)
        dh = (sr - sl) / self.track
        mid = self.heading + 0.5 * dh
        self.x += ds * math.cos(mid)
        self.y += ds * math.sin(mid)
        self.heading += dh


def scan_ranges(distance: float, width: float, noise: float, rng: random.Random) -> list[float]:
    """The 360 rays (angle ``-pi + k 2pi/360``) of a LIDAR ``distance`` [m] behind a flat face.

    A ray at angle ``phi`` hits the face when ``|distance tan(phi)| <= width / 2``, at range
    ``distance / cos(phi)``; others see nothing (``inf``).
    """
    out = []
    for k in range(RAYS):
        phi = -math.pi + k * 2.0 * math.pi / RAYS
        c = math.cos(phi)
        r = math.inf
        if distance > 0 and c > 0 and abs(distance * math.tan(phi)) <= 0.5 * width:
            r = distance / c + (rng.gauss(0.0, noise) if noise > 0 else 0.0)
            if not RANGE_MIN <= r <= RANGE_MAX:
                r = math.inf
        out.append(r)
    return out


def floats(text: str, n: int, name: str) -> list[float]:
    """``n`` floats from ``"a,b,c"`` (one value is repeated ``n`` times)."""
    values = [float(x) for x in text.split(",") if x.strip()]
    if len(values) == 1:
        values = values * n
    if len(values) != n:
        raise SystemExit(f"world: --{name} needs 1 or {n} values, got {len(values)}")
    return values


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="world.py", description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int, required=True)
    p.add_argument("--positions", required=True, help="front bumpers, leader first [m]")
    p.add_argument("--tau", default="0.9", help="speed lag of each robot [s]")
    p.add_argument("--lengths", default="0.0", help="length of each robot [m]")
    p.add_argument("--lidar-offset", type=float, default=0.2, help="LIDAR behind front [m]")
    p.add_argument("--width", type=float, default=WIDTH, help="rear face width [m]")
    p.add_argument("--odom-noise", type=float, default=0.0, help="[m/s]")
    p.add_argument("--imu-noise", type=float, default=0.0, help="[m/s^2]")
    p.add_argument("--scan-noise", type=float, default=0.0, help="[m]")
    p.add_argument("--rate", type=float, default=100.0, help="physics rate [Hz]")
    p.add_argument("--odom-rate", type=float, default=50.0, help="[Hz]")
    p.add_argument("--scan-rate", type=float, default=10.0, help="[Hz]")
    p.add_argument("--namespace", default="/robot{k}", help="{k} = index + 1")
    p.add_argument("--seed", type=int, default=0)
    return p


class World:
    """The ROS node: physics thread, publishers, cmd_vel subscribers."""

    def __init__(self, args: argparse.Namespace, rospy: Any) -> None:
        Twist = importlib.import_module("geometry_msgs.msg").Twist
        Odometry = importlib.import_module("nav_msgs.msg").Odometry
        sensor = importlib.import_module("sensor_msgs.msg")
        Imu, LaserScan = sensor.Imu, sensor.LaserScan

        self.rospy = rospy
        self.args = args
        n = args.robots
        pos = floats(args.positions, n, "positions")
        taus = floats(args.tau, n, "tau")
        lengths = floats(args.lengths, n, "lengths")
        self.robots = [Robot(pos[k], taus[k], lengths[k]) for k in range(n)]
        self.rng = random.Random(args.seed)
        self.lock = threading.Lock()
        self.Odometry, self.Imu, self.LaserScan = Odometry, Imu, LaserScan
        self.ns = [args.namespace.format(k=k + 1, i=k) for k in range(n)]
        pub = rospy.Publisher
        self.odom = [pub(ns + "/odom", Odometry, queue_size=5) for ns in self.ns]
        self.imu = [pub(ns + "/imu", Imu, queue_size=5) for ns in self.ns]
        self.scan = [pub(ns + "/scan", LaserScan, queue_size=2) for ns in self.ns]
        self.truth = [pub(ns + "/truth", Odometry, queue_size=5) for ns in self.ns]
        for k, ns in enumerate(self.ns):
            rospy.Subscriber(ns + "/cmd_vel", Twist, self._cmd, callback_args=k, tcp_nodelay=True)

    def _cmd(self, msg: Any, k: int) -> None:
        with self.lock:
            self.robots[k].cmd_v = float(msg.linear.x)
            self.robots[k].cmd_w = float(msg.angular.z)

    def _header(self, msg: Any, stamp: Any, frame: str) -> None:
        msg.header.stamp = stamp
        msg.header.frame_id = frame

    def publish_odom(self, stamp: Any) -> None:
        a = self.args
        for k, r in enumerate(self.robots):
            with self.lock:
                x, y, h, v, acc = r.x, r.y, r.heading, r.v, r.a
            od = self.Odometry()
            self._header(od, stamp, "odom")
            od.child_frame_id = "base_link"
            od.pose.pose.position.x = x - r.x0
            od.pose.pose.position.y = y
            od.pose.pose.orientation.z = math.sin(0.5 * h)
            od.pose.pose.orientation.w = math.cos(0.5 * h)
            od.twist.twist.linear.x = v + (self.rng.gauss(0.0, a.odom_noise) if a.odom_noise else 0)
            self.odom[k].publish(od)
            imu = self.Imu()
            self._header(imu, stamp, "imu_link")
            imu.orientation = od.pose.pose.orientation
            imu.linear_acceleration.x = acc + (
                self.rng.gauss(0.0, a.imu_noise) if a.imu_noise else 0.0
            )
            imu.linear_acceleration.z = 9.81
            self.imu[k].publish(imu)
            tr = self.Odometry()
            self._header(tr, stamp, "world")
            tr.child_frame_id = "front_bumper"
            tr.pose.pose.position.x = x
            tr.pose.pose.orientation = od.pose.pose.orientation
            tr.twist.twist.linear.x = v
            tr.twist.twist.angular.x = acc
            self.truth[k].publish(tr)

    def publish_scans(self, stamp: Any) -> None:
        a = self.args
        for k, r in enumerate(self.robots):
            sc = self.LaserScan()
            self._header(sc, stamp, "laser")
            sc.angle_min = -math.pi
            sc.angle_increment = 2.0 * math.pi / RAYS
            sc.angle_max = sc.angle_min + (RAYS - 1) * sc.angle_increment
            sc.scan_time = 1.0 / a.scan_rate
            sc.range_min, sc.range_max = RANGE_MIN, RANGE_MAX
            with self.lock:
                ahead = self.robots[k - 1] if k > 0 else None
                dist = ahead.x - ahead.length - r.x + a.lidar_offset if ahead else -1.0
            sc.ranges = scan_ranges(dist, a.width, a.scan_noise, self.rng)
            self.scan[k].publish(sc)

    def run(self) -> None:
        """Step the physics at ``--rate`` (wall clock) and publish at the sensor rates."""
        import time

        a = self.args
        rospy = self.rospy
        period = 1.0 / a.rate
        last = time.monotonic()
        next_odom = next_scan = last
        while not rospy.is_shutdown():
            time.sleep(period)
            now = time.monotonic()
            with self.lock:
                for r in self.robots:
                    r.step(now - last)
            last = now
            stamp = rospy.Time.now()
            if now >= next_odom:
                self.publish_odom(stamp)
                next_odom += 1.0 / a.odom_rate
            if now >= next_scan:
                self.publish_scans(stamp)
                next_scan += 1.0 / a.scan_rate


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    rospy = importlib.import_module("rospy")
    rospy.init_node("platoonlab_world", anonymous=False)
    World(args, rospy).run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
