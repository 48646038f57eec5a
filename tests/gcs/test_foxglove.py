"""The Foxglove bridge: a real Zenoh bus in, a real foxglove-sdk WebSocket server out.

A vehicle-side bus sends a signed VehicleState; a WebSocket client speaking Foxglove's
protocol (``foxglove.sdk.v1``: JSON ``advertise``/``subscribe``, binary message data with
opcode 1, subscription id, log time, payload) must receive the very CDR bytes, on a
channel that names our ROS 2 type.
"""

from __future__ import annotations

import json
import math
import struct
import time
from collections.abc import Iterator
from typing import Any

import pytest

pytest.importorskip("foxglove", reason="foxglove-sdk not installed (pip install '.[foxglove]')")

from websockets.sync.client import connect

from platoonlab.gcs.foxglove import FoxgloveBridge, schema
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus
from platoonlab.runtime.launch import free_port

KEY = b"0123456789abcdef0123456789abcdef"
PLATOON = "lab"


@pytest.fixture
def buses() -> Iterator[tuple[Bus, Bus]]:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with Bus([endpoint], [], KEY) as vehicle, Bus([], [endpoint], KEY) as gcs:
        time.sleep(0.3)  # let the peers connect
        yield vehicle, gcs


def state(bus: Bus, key: str, p: float) -> Any:
    return bus.send(
        key, "VehicleState", vehicle=1, t=1.0, p=p, v=1.0, a=0.0, u=0.0, gap=math.nan, mode=2
    )


def test_schema_carries_the_dependencies_like_a_rosbag2_mcap() -> None:
    s = schema("LinkStats")
    assert s.name == "platoonlab_msgs/msg/LinkStats"
    assert s.encoding == "ros2msg"
    assert b"\nMSG: platoonlab_msgs/Link\n" in s.data


def test_the_bridge_republishes_the_bus_bytes(buses: tuple[Bus, Bus]) -> None:
    vehicle, gcs = buses
    key = keys.vehicle(PLATOON, 1, "state")
    with FoxgloveBridge(gcs, PLATOON, port=0) as bridge:
        state(vehicle, key, 0.0)  # the channel is created by the first message
        with connect(f"ws://127.0.0.1:{bridge.port}", subprotocols=["foxglove.sdk.v1"]) as ws:
            channel = None
            deadline = time.monotonic() + 10.0
            while channel is None and time.monotonic() < deadline:
                state(vehicle, key, 0.0)  # until the bus delivers one and a channel exists
                try:
                    msg = json.loads(ws.recv(timeout=0.5))
                except TimeoutError:
                    continue
                if msg.get("op") == "advertise":
                    channel = next(c for c in msg["channels"] if c["topic"] == "/" + key)
            assert channel is not None, "channel never advertised"
            assert channel["encoding"] == "cdr"
            assert channel["schemaName"] == "platoonlab_msgs/msg/VehicleState"
            ws.send(
                json.dumps(
                    {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": channel["id"]}]}
                )
            )
            sent: set[bytes] = set()
            payload, sub = b"", -1
            deadline = time.monotonic() + 10.0
            while payload not in sent:
                assert time.monotonic() < deadline, "no message data for the subscription"
                sent.add(msgs.encode(state(vehicle, key, 42.0)))
                try:
                    frame = ws.recv(timeout=0.5)
                except TimeoutError:
                    continue
                if isinstance(frame, bytes) and frame[0] == 1:  # opcode: message data
                    sub, _log_time = struct.unpack_from("<IQ", frame, 1)
                    payload = frame[13:]
            assert sub == 7
    assert bridge.forwarded >= 2
