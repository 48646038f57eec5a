"""The maneuver protocol: the messages the vehicles coordinate with, as Plexe's join.

The leader (slot 0) is the coordinator, as in Segata et al. (2014), "Supporting platooning
maneuvers through IVC: an initial protocol analysis for the JOIN maneuver", WONS, sec. III:
a joiner asks the leader, the leader lets the platoon open a gap, the joiner says when it is
in position, the leader tells it to merge. Leave and cut-in follow the same pattern (the
sequences are in :mod:`platoonlab.maneuver.agent`). Messages are reliable and delivered
after the comms delay Δ at the receiver's next controller tick, in every engine.

The codes are one :class:`Code` enum, the same in every engine, bag and message
(``platoonlab_msgs/msg/Maneuver``): never restate them as integers elsewhere.
"""

from __future__ import annotations

from enum import IntEnum
from typing import Any, NamedTuple

COORDINATOR = 0
"""The slot that coordinates every maneuver (the leader)."""
ALL = -1
"""The receiver of a broadcast."""


class Code(IntEnum):
    """What a :class:`ManeuverMessage` says."""

    JOIN_REQUEST = 1  # joiner -> leader
    JOIN_ACCEPT = 2  # leader -> all: open the gap for the joiner
    GAP_OPEN = 3  # rear vehicle (or the cut-in's follower) -> leader: the gap is open
    IN_POSITION = 4  # joiner -> leader: beside its gap for 1 s
    MERGE = 5  # leader -> all: the joiner changes lanes
    MERGED = 6  # joiner -> all: in the lane, the "after" neighbour sets apply
    LEAVE_REQUEST = 7  # leaver -> leader
    LEAVE_ACCEPT = 8  # leader -> all: the leaver changes lanes
    LEFT = 9  # leaver -> all: out of the lane, links to and from it are dropped
    GAP_CLOSED = 10  # rear vehicle (or the cut-in's follower) -> leader: the gap is closed
    CUT_IN_DETECTED = 11  # follower -> all: a foreign vehicle ahead (value: its range [m])
    CUT_OUT_DETECTED = 12  # follower -> all: it is gone
    DONE = 13  # leader -> all: the maneuver is complete

    @property
    def label(self) -> str:
        """The name as written in events and bags (``join_request``)."""
        return self.name.lower()


class ManeuverMessage(NamedTuple):
    """One message of maneuver ``maneuver`` (its index in ``[[maneuvers]]``), sent at ``t``
    [s] by slot ``sender`` to slot ``receiver`` (:data:`ALL` = every vehicle); ``value`` a
    number the code gives a meaning to (the range of a cut-in [m]), else NaN."""

    t: float
    maneuver: int
    code: Code
    sender: int
    receiver: int
    value: float = float("nan")

    def to(self, index: int) -> bool:
        """Is it for slot ``index`` (sent to it, or to all by another vehicle)?"""
        return self.receiver == index or (self.receiver == ALL and self.sender != index)

    def event(self, kind: str) -> dict[str, Any]:
        """The record of a result's ``maneuver_events`` (``kind``: the maneuver's)."""
        return {
            "t": float(self.t),
            "maneuver": int(self.maneuver),
            "kind": kind,
            "code": self.code.label,
            "sender": int(self.sender),
            "receiver": int(self.receiver),
            "value": None if self.value != self.value else float(self.value),
        }
