"""The ``"ros1"`` hardware adapter: a vehicle process driving a ROS 1 robot through its bridge.

Runs inside the vehicle process (:mod:`platoonlab.runtime.vehicle`, no ROS needed there);
the robot's bridge (:mod:`platoonlab.ros1.bridge`) runs next to the robot's ROS master.

- :meth:`RosAdapter.command` sends the low-level loop's output on ``vehicle/<i>/actuate``
  (a ``ControlCommand``; the bridge turns ``v_ref`` into ``cmd_vel``). Before START the
  speed reference is 0: a robot never moves before the scenario runs.
- :meth:`RosAdapter.read` returns the newest ``vehicle/<i>/robot`` reading (odometry,
  IMU, gap = front range minus the LIDAR offset), stamped with platform time by the caller,
  never with ROS time; the gap is NaN when the reading is older than
  ``[runtime] gap_timeout`` or the LIDAR saw nothing.
- :meth:`RosAdapter.close` sends a last zero speed (the bridge's watchdog would zero it
  within 0.2 s anyway).

Importing this module registers the adapter: ``[runtime] adapter = "ros1"``.
"""

from __future__ import annotations

import math
import threading
from typing import Any

from platoonlab.config import Config
from platoonlab.errors import ConfigError
from platoonlab.modes import VehicleMode
from platoonlab.ros1 import wire
from platoonlab.runtime.adapter import HardwareAdapter, Readings, register_adapter
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock, wall_ns

NAN = math.nan


def check_time_scale(config: Config) -> None:
    """A real robot moves in wall-clock time: ``[runtime] time_scale`` must be 1."""
    if config.runtime.time_scale != 1.0:
        raise ConfigError(
            "runtime.time_scale: must be 1 with ROS 1 robots (they move in wall-clock time),"
            f" got {config.runtime.time_scale:g}"
        )


class RosAdapter:
    """The plant side of vehicle ``index`` when its vehicle is a ROS 1 robot."""

    def __init__(self, config: Config, index: int, bus: Bus, clock: PlatformClock) -> None:
        check_time_scale(config)
        wire.register()
        self.config = config
        self.index = index
        self.bus = bus
        self.clock = clock
        self.pid = config.runtime.platoon_id
        self.key = wire.key(self.pid, index, wire.ACTUATE)
        self._lock = threading.Lock()
        self._newest: Any = None  # newest RobotReading
        self._rx_ns = 0  # when it arrived, wall clock [ns]
        self.readings = 0
        bus.subscribe(wire.key(self.pid, index, wire.ROBOT), self._rx)

    def _rx(self, rec: Received) -> None:
        if rec.vehicle != self.index or int(rec.msg.vehicle) != self.index:
            return
        with self._lock:
            self._newest = rec.msg
            self._rx_ns = rec.rx_ns
            self.readings += 1

    def step(self, t: float) -> None:  # noqa: ARG002 (the HardwareAdapter signature)
        """A robot moves by itself: nothing to integrate."""
        return

    def command(self, t: float, u: float, v_ref: float) -> None:
        """Send the low-level output; ``v_ref`` [m/s] becomes the robot's ``cmd_vel``."""
        speed = v_ref if self.clock.running() else 0.0
        self._send(t, u, speed)

    def _send(self, t: float, u: float, v_ref: float) -> None:
        self.bus.send(
            self.key,
            "ControlCommand",
            vehicle=self.index,
            t=t,
            u=u,
            u_applied=u,
            v_ref=v_ref,
            p_est=NAN,
            v_est=NAN,
            a_est=NAN,
            gap=NAN,
            spacing_error=NAN,
            mode=VehicleMode.IDLE,  # the robot's driver: no supervisor
            period=0.0,
        )

    def read(self, t: float) -> Readings:
        """The newest reading of the robot (zeros before the first one)."""
        with self._lock:
            m, rx_ns = self._newest, self._rx_ns
        if m is None:
            return Readings(t=t, odom_p=0.0, odom_v=0.0, imu_a=0.0, gap=NAN)
        age = (wall_ns() - rx_ns) * 1e-9 * self.config.runtime.time_scale
        gap = float(m.gap) if age <= self.config.runtime.gap_timeout else NAN
        imu_a = float(m.imu_a)
        return Readings(
            t=t,
            odom_p=float(m.odom_p),
            odom_v=float(m.odom_v),
            imu_a=imu_a if math.isfinite(imu_a) else 0.0,
            gap=gap,
        )

    def close(self) -> None:
        """Ask for zero speed once more on the way out."""
        self._send(self.clock.now(), 0.0, 0.0)


def _factory(config: Config, index: int, bus: Bus, clock: PlatformClock) -> HardwareAdapter:
    return RosAdapter(config, index, bus, clock)


register_adapter("ros1", _factory)
