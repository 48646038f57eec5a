"""The bridge's two topics on our bus, and the message type they add to ``platoonlab_msgs``.

=====================================  ====================  ===============================
key expression                         type                  sent by, rate
=====================================  ====================  ===============================
``platoon/<id>/vehicle/<i>/actuate``   ControlCommand        ros1 adapter, ``lowlevel.rate``
``platoon/<id>/vehicle/<i>/robot``     RobotReading (ours)   bridge, on every ``/odom``
=====================================  ====================  ===============================

``actuate`` carries the low-level loop's output (``v_ref`` becomes ``cmd_vel``);
``robot`` carries odometry, IMU and range with their ROS stamps (see ``RobotReading.msg``).
:func:`register` adds both to :data:`platoonlab.runtime.keys.MSGTYPE` and the
``RobotReading`` definition to the ``platoonlab_msgs`` typestore, so that
:class:`~platoonlab.runtime.bus.Bus` signs, verifies, decodes and records them like its own.
"""

from __future__ import annotations

from importlib import resources

from rosbags.typesys import get_types_from_msg

from platoonlab.io import msgs
from platoonlab.runtime import keys

ACTUATE = "actuate"
ROBOT = "robot"
READING = "RobotReading"
TOPICS = {ACTUATE: "ControlCommand", ROBOT: READING}
"""Bus topic -> message type (``platoonlab_msgs/msg/<name>``)."""


def definition() -> str:
    """The text of ``RobotReading.msg``."""
    return (
        resources.files(__package__).joinpath("msg").joinpath(f"{READING}.msg").read_text("utf-8")
    )


def register() -> None:
    """Make the bus and the recorder know the bridge's topics (idempotent)."""
    store = msgs.typestore()
    if msgs.msgtype(READING) not in store.types:
        store.register(get_types_from_msg(definition(), msgs.msgtype(READING)))
    for topic, name in TOPICS.items():
        keys.MSGTYPE.setdefault(topic, name)


def key(platoon: str, index: int, topic: str) -> str:
    """The key expression of one of the bridge's topics for vehicle ``index``."""
    return keys.vehicle(platoon, index, topic)
