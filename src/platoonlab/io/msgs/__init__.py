"""The ``platoonlab_msgs`` ROS 2 message package: definitions, typestore, CDR codec.

The ``.msg`` files in ``platoonlab_msgs/msg/`` are the one schema of the platform: the
vehicle processes put exactly these CDR bytes on the Zenoh bus and the recorder writes
the same bytes into rosbag2 (MCAP) bags, so ``ros2 bag``, Foxglove and rosbags read them.

>>> from platoonlab.io import msgs
>>> data = msgs.encode(msgs.make("Heartbeat", vehicle=1, seq=1, stamp_ns=0, t=0.0,
...                               mode=0, started=False, recording=False))
>>> msgs.decode(data, "Heartbeat").vehicle
1
"""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from importlib import resources
from typing import Any

from rosbags.serde import SerdeError
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from platoonlab.errors import InputError

PACKAGE = "platoonlab_msgs"
NAMES = (
    "Link",
    "SenderStats",
    "VehicleState",
    "ControlCommand",
    "LinkStats",
    "Heartbeat",
    "GcsCommand",
    "VehicleStatus",
    "Maneuver",
)
"""Our message types (``Link`` and ``SenderStats`` first: others hold arrays of them)."""
APPENDED: dict[str, dict[str, Any]] = {
    "VehicleState": {"lane": 0},
    "VehicleStatus": {"lane": 0, "phase": ""},
}
"""Fields appended to a type after bags were recorded with it, with the value an old
message has: :func:`make` fills them in when not given, :func:`decode` reads an old
message (without them) as the current type with these values."""
LEGACY = "platoonlab_legacy"
"""Package the types as they were before :data:`APPENDED` are registered under."""


def msgtype(name: str) -> str:
    """Full ROS 2 type name, ``"VehicleState"`` -> ``"platoonlab_msgs/msg/VehicleState"``."""
    return name if "/" in name else f"{PACKAGE}/msg/{name}"


def definition(name: str) -> str:
    """The text of ``platoonlab_msgs/msg/<name>.msg``."""
    files = resources.files(__package__).joinpath(PACKAGE, "msg")
    return files.joinpath(f"{name}.msg").read_text(encoding="utf-8")


@cache
def typestore() -> Typestore:
    """A ROS 2 Humble typestore (standard types) with ``platoonlab_msgs`` registered."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    types: dict[str, Any] = {}
    for name in NAMES:
        types.update(get_types_from_msg(definition(name), msgtype(name)))
    for name, appended in APPENDED.items():
        types.update(get_types_from_msg(_legacy_definition(name, appended), _legacy(name)))
    store.register(types)
    return store


def _legacy(name: str) -> str:
    return f"{LEGACY}/msg/{name}"


def _legacy_definition(name: str, appended: Mapping[str, Any]) -> str:
    """The definition of ``name`` without its appended fields (array types of our package
    keep pointing at the current ones, which never changed)."""
    kept = []
    for line in definition(name).splitlines():
        words = line.split("#", 1)[0].split()
        if len(words) == 2 and words[1] in appended:
            continue
        kept.append(line)
    return "\n".join(kept) + "\n"


def make(name: str, **fields: Any) -> Any:
    """A message object of type ``name`` (every field must be given, except the
    :data:`APPENDED` ones, which default to what an old message has)."""
    cls = typestore().types[msgtype(name)]
    for field, value in APPENDED.get(name, {}).items():
        fields.setdefault(field, value)
    return cls(**fields)


def encode(message: Any) -> bytes:
    """CDR bytes of a message object (little endian, as ROS 2 writes them)."""
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))


def decode(data: bytes | memoryview, name: str) -> Any:
    """The message object of type ``name`` in CDR ``data``; :class:`InputError` if malformed."""
    try:
        return typestore().deserialize_cdr(data, msgtype(name))
    except _ERRORS as exc:
        short = name.rpartition("/")[2]
        if short in APPENDED and name in (short, msgtype(short)):
            try:  # recorded before the appended fields existed
                old = typestore().deserialize_cdr(data, _legacy(short))
            except _ERRORS:
                pass
            else:
                names = [f for f, _ in typestore().fielddefs[_legacy(short)][1]]
                return make(short, **{f: getattr(old, f) for f in names})
        raise InputError(f"{msgtype(name)}: malformed CDR message ({exc})") from None


_ERRORS = (SerdeError, ValueError, IndexError, KeyError, TypeError, UnicodeDecodeError)


def constant(name: str, const: str) -> int:
    """The value of a constant of a message type (``constant("GcsCommand", "ESTOP")``)."""
    value: int = getattr(typestore().types[msgtype(name)], const)
    return value


def constants(name: str, prefix: str = "") -> dict[str, int]:
    """Every integer constant of message type ``name`` whose name starts with ``prefix``, in
    the order of the ``.msg`` file (``constants("VehicleState", "MODE_")``: the mode codes,
    which are :class:`platoonlab.modes.VehicleMode`)."""
    out: dict[str, int] = {}
    for line in definition(name).splitlines():
        text = line.split("#", 1)[0].strip()
        if "=" not in text:
            continue
        _type, _, assign = text.partition(" ")
        key = assign.split("=", 1)[0].strip()
        if key.startswith(prefix):
            out[key] = constant(name, key)
    return out
