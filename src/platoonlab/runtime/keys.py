"""Zenoh key expressions of a platoon (listed in the :mod:`platoonlab.runtime` docstring).

Every key expression has one *sender*, the principal whose key signs it
(:mod:`~platoonlab.runtime.auth`): ``platoon/<id>/vehicle/<i>/...`` is ``"vehicle/<i>"``,
``platoon/<id>/gcs/...`` is ``"gcs"``, ``platoon/<id>/traffic/<k>/...`` is ``"traffic/<k>"``
(the process of the ``k``-th cut-in intruder, :mod:`~platoonlab.runtime.traffic`).
"""

from __future__ import annotations

TOPICS = ("state", "cmd", "links", "heartbeat", "truth", "status")
"""Per-vehicle topics every vehicle sends."""
MANEUVER = "maneuver"
"""The per-vehicle topic of the maneuver protocol (sent only with ``[[maneuvers]]``)."""
TRAFFIC = "traffic"
"""The key segment and principal prefix of the traffic processes."""

MSGTYPE = {
    "state": "VehicleState",
    "cmd": "ControlCommand",
    "links": "LinkStats",
    "heartbeat": "Heartbeat",
    "truth": "VehicleState",
    "status": "VehicleStatus",
    "maneuver": "Maneuver",
    "command": "GcsCommand",
    "gcs_heartbeat": "Heartbeat",
}
"""Message type (``platoonlab_msgs/msg/<name>``) of each topic (``gcs_heartbeat``: the GCS's
heartbeat on ``gcs/heartbeat``)."""


def vehicle(platoon: str, i: int, topic: str) -> str:
    """``platoon/<platoon>/vehicle/<i>/<topic>``."""
    return f"platoon/{platoon}/vehicle/{i}/{topic}"


def vehicles(platoon: str, topic: str) -> str:
    """The wildcard of one topic of every vehicle."""
    return f"platoon/{platoon}/vehicle/*/{topic}"


def traffic(platoon: str, k: int, topic: str) -> str:
    """``platoon/<platoon>/traffic/<k>/<topic>`` (a traffic vehicle sends ``truth`` and
    ``heartbeat``)."""
    return f"platoon/{platoon}/{TRAFFIC}/{k}/{topic}"


def traffics(platoon: str, topic: str) -> str:
    """The wildcard of one topic of every traffic vehicle."""
    return f"platoon/{platoon}/{TRAFFIC}/*/{topic}"


def gcs_command(platoon: str) -> str:
    """``platoon/<platoon>/gcs/command``."""
    return f"platoon/{platoon}/gcs/command"


def gcs_heartbeat(platoon: str) -> str:
    """``platoon/<platoon>/gcs/heartbeat``: the GCS is alive (sent by ``platoonlab launch``)."""
    return f"platoon/{platoon}/gcs/heartbeat"


def parse(key: str) -> tuple[int | None, str]:
    """``(vehicle index or None, topic)`` of a key expression of ours."""
    parts = key.split("/")
    if len(parts) == 5 and parts[2] == "vehicle" and parts[3].isdigit():
        return int(parts[3]), parts[4]
    if len(parts) == 4 and parts[2] == "gcs" and parts[3] == "heartbeat":
        return None, "gcs_heartbeat"
    return None, parts[-1]


def principal(i: int) -> str:
    """The principal name of vehicle ``i``: ``"vehicle/<i>"``."""
    return f"vehicle/{i}"


def traffic_principal(k: int) -> str:
    """The principal name of traffic vehicle ``k``: ``"traffic/<k>"``."""
    return f"{TRAFFIC}/{k}"


def traffic_index(key: str) -> int | None:
    """The traffic vehicle index of a key expression (None when not a traffic one)."""
    parts = key.split("/")
    if len(parts) == 5 and parts[2] == TRAFFIC and parts[3].isdigit():
        return int(parts[3])
    return None


def principal_index(name: str) -> int | None:
    """The vehicle index of a principal name (None for ``"gcs"`` and anything else)."""
    head, _, tail = name.partition("/")
    return int(tail) if head == "vehicle" and tail.isdigit() else None


def sender(key: str) -> str | None:
    """The principal that signs ``key`` (None: not a key expression of a platoon sender)."""
    parts = key.split("/")
    if len(parts) == 5 and parts[0] == "platoon" and parts[2] == "vehicle" and parts[3].isdigit():
        return principal(int(parts[3]))
    if len(parts) == 5 and parts[0] == "platoon" and parts[2] == TRAFFIC and parts[3].isdigit():
        return traffic_principal(int(parts[3]))
    if len(parts) == 4 and parts[0] == "platoon" and parts[2] == "gcs":
        return "gcs"
    return None


def bag_topic(key: str) -> str:
    """The ROS topic name a key expression is recorded under (``/`` + key)."""
    return "/" + key
