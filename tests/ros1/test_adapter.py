"""The "ros1" adapter in a vehicle process, against a bridge's messages on a real Zenoh bus."""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from platoonlab.config import Config, loads
from platoonlab.errors import ConfigError
from platoonlab.ros1 import adapter as ros_adapter
from platoonlab.ros1 import wire
from platoonlab.runtime.adapter import ADAPTERS
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock, wall_ns

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
KEY = b"0123456789abcdef0123"


def config(extra: str = "") -> Config:
    text = PAPER.read_text(encoding="utf-8")
    return loads(text + f'\n[runtime]\nkey = "{KEY.decode()}"\ngap_timeout = 0.3\n{extra}')


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


@pytest.fixture
def buses() -> Iterator[tuple[Bus, Bus]]:
    ep = f"tcp/127.0.0.1:{free_port()}"
    with Bus([ep], [], KEY) as vehicle, Bus([], [ep], KEY) as bridge:
        yield vehicle, bridge


def until(cond: Callable[[], bool], timeout: float = 10.0) -> None:
    end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > end:
            raise AssertionError("condition not met in time")
        time.sleep(0.01)


def reading(**fields: Any) -> dict[str, Any]:
    base: dict[str, Any] = {
        "vehicle": 1, "t": 0.0, "odom_ros_ns": 1, "odom_rx_ns": 2, "odom_p": 1.5,
        "odom_v": 0.4, "imu_ros_ns": 3, "imu_a": 0.1, "scan_ros_ns": 4, "scan_rx_ns": 5,
        "range": 0.95, "gap": 0.75, "cmd_v": 0.4, "watchdog": 1,
    }  # fmt: skip
    base.update(fields)
    return base


def test_registered_as_ros1() -> None:
    assert "ros1" in ADAPTERS


def test_readings_in_and_gap_lost_when_stale(buses: tuple[Bus, Bus]) -> None:
    vehicle_bus, bridge_bus = buses
    cfg = config()
    a = ros_adapter.RosAdapter(cfg, 1, vehicle_bus, PlatformClock())
    assert math.isnan(a.read(0.0).gap)  # nothing heard yet
    key = wire.key(cfg.runtime.platoon_id, 1, wire.ROBOT)
    other = wire.key(cfg.runtime.platoon_id, 2, wire.ROBOT)

    def send() -> bool:
        bridge_bus.send(other, wire.READING, **reading(vehicle=2, gap=9.0))  # not ours
        bridge_bus.send(key, wire.READING, **reading())
        return a.readings > 0

    until(send)
    r = a.read(2.0)
    assert (r.t, r.odom_p, r.odom_v, r.imu_a, r.gap) == (2.0, 1.5, 0.4, 0.1, 0.75)
    time.sleep(0.4)  # longer than runtime.gap_timeout = 0.3 s without a reading
    stale = a.read(2.5)
    assert math.isnan(stale.gap)
    assert stale.odom_p == 1.5  # odometry is held, only the range counts as lost
    bridge_bus.send(key, wire.READING, **reading(imu_a=math.nan))
    until(lambda: a.read(3.0).gap == 0.75)
    assert a.read(3.0).imu_a == 0.0  # no IMU yet: no acceleration measured


def test_commands_out_zero_before_start_and_on_close(buses: tuple[Bus, Bus]) -> None:
    vehicle_bus, bridge_bus = buses
    cfg = config()
    clock = PlatformClock()
    a = ros_adapter.RosAdapter(cfg, 1, vehicle_bus, clock)
    got: list[Any] = []
    lock = threading.Lock()

    def rx(rec: Received) -> None:
        with lock:
            got.append(rec.msg)

    wire.register()
    bridge_bus.subscribe(wire.key(cfg.runtime.platoon_id, 1, wire.ACTUATE), rx)

    def sent(speed: float) -> Callable[[], bool]:
        def check() -> bool:
            a.command(clock.now(), 0.2, 0.5)
            with lock:
                return bool(got) and float(got[-1].v_ref) == speed

        return check

    until(sent(0.0))  # before START a robot never moves
    clock.start(wall_ns() - 1_000_000_000)
    until(sent(0.5))
    with lock:
        assert float(got[-1].u) == 0.2
        got.clear()
    a.close()
    # Commands sent before close() may still be in flight (in order, from one publisher):
    # wait for the zero that close() sends, then it must stay the last word.
    until(lambda: any(float(m.v_ref) == 0.0 for m in list(got)))
    time.sleep(0.2)
    with lock:
        assert float(got[-1].v_ref) == 0.0


def test_time_scale_must_be_one() -> None:
    with pytest.raises(ConfigError, match=r"runtime.time_scale: must be 1 with ROS 1 robots"):
        ros_adapter.check_time_scale(config("time_scale = 3.0"))
