"""Zenoh key expressions of a platoon (listed in the :mod:`platoonlab.runtime` docstring)."""

from __future__ import annotations

TOPICS = ("state", "cmd", "links", "heartbeat", "truth")
"""Per-vehicle topics."""

MSGTYPE = {
    "state": "VehicleState",
    "cmd": "ControlCommand",
    "links": "LinkStats",
    "heartbeat": "Heartbeat",
    "truth": "VehicleState",
    "command": "GcsCommand",
}
"""Message type (``platoonlab_msgs/msg/<name>``) of each topic."""


def vehicle(platoon: str, i: int, topic: str) -> str:
    """``platoon/<platoon>/vehicle/<i>/<topic>``."""
    return f"platoon/{platoon}/vehicle/{i}/{topic}"


def vehicles(platoon: str, topic: str) -> str:
    """The wildcard of one topic of every vehicle."""
    return f"platoon/{platoon}/vehicle/*/{topic}"


def gcs_command(platoon: str) -> str:
    """``platoon/<platoon>/gcs/command``."""
    return f"platoon/{platoon}/gcs/command"


def parse(key: str) -> tuple[int | None, str]:
    """``(vehicle index or None, topic)`` of a key expression of ours."""
    parts = key.split("/")
    if len(parts) == 5 and parts[2] == "vehicle" and parts[3].isdigit():
        return int(parts[3]), parts[4]
    return None, parts[-1]


def bag_topic(key: str) -> str:
    """The ROS topic name a key expression is recorded under (``/`` + key)."""
    return "/" + key
