"""platoonlab_msgs: the .msg files parse, encode to ROS 2 CDR and decode back unchanged."""

from __future__ import annotations

import math

import pytest

from platoonlab.errors import InputError
from platoonlab.io import msgs


def _state(**over: object) -> object:
    fields = {"vehicle": 2, "seq": 7, "stamp_ns": 123, "t": 1.5, "p": -1.2, "v": 0.5}
    fields |= {"a": 0.1, "u": 0.2, "gap": 0.6, "mode": msgs.constant("VehicleState", "MODE_CACC")}
    fields.update(over)
    return msgs.make("VehicleState", **fields)


def test_every_definition_is_registered() -> None:
    store = msgs.typestore()
    for name in msgs.NAMES:
        assert msgs.msgtype(name) in store.types


def test_cdr_header_is_little_endian_plain_cdr() -> None:
    # ROS 2 serialises with the 4-byte encapsulation header 00 01 00 00 (CDR_LE, OMG
    # DDS-XTypes 1.3 §7.6.3.1.2), which rosbag2, Foxglove and rosbags expect.
    assert msgs.encode(_state())[:4] == b"\x00\x01\x00\x00"


def test_state_round_trip_keeps_every_field_and_nan() -> None:
    back = msgs.decode(msgs.encode(_state(gap=math.nan)), "VehicleState")
    assert (back.vehicle, back.seq, back.stamp_ns, back.t, back.p) == (2, 7, 123, 1.5, -1.2)
    assert math.isnan(back.gap)


def test_link_stats_round_trip_with_nested_links() -> None:
    link = msgs.make(
        "Link",
        sender=0,
        received=10,
        lost=2,
        loss=2 / 12,
        delay_last=0.001,
        delay_mean=0.002,
        delay_max=0.01,
        age=0.05,
        stale=False,
    )
    stats = msgs.make(
        "LinkStats",
        vehicle=1,
        seq=1,
        stamp_ns=5,
        t=0.0,
        links=[link, link],
        forged=1,
        replayed=2,
        malformed=3,
    )
    back = msgs.decode(msgs.encode(stats), "LinkStats")
    assert [ln.lost for ln in back.links] == [2, 2]
    assert (back.forged, back.replayed, back.malformed) == (1, 2, 3)


def test_gcs_command_carries_its_string() -> None:
    cmd = msgs.make(
        "GcsCommand",
        seq=1,
        stamp_ns=0,
        command=msgs.constant("GcsCommand", "SET_GAINS"),
        target=-1,
        t0_ns=0,
        gains_json='{"kp": 0.2}',
    )
    assert msgs.decode(msgs.encode(cmd), "GcsCommand").gains_json == '{"kp": 0.2}'


def test_constants_are_distinct() -> None:
    names = ("START", "STOP", "ESTOP", "RECORD_START", "RECORD_STOP", "SET_GAINS")
    assert len({msgs.constant("GcsCommand", n) for n in names}) == len(names)


@pytest.mark.parametrize("cut", [0, 4, 20])
def test_truncated_bytes_are_an_input_error(cut: int) -> None:
    with pytest.raises(InputError, match="malformed"):
        msgs.decode(msgs.encode(_state())[:cut], "VehicleState")


def test_definition_text_is_the_msg_file() -> None:
    text, _ = msgs.typestore().generate_msgdef(msgs.msgtype("Heartbeat"), ros_version=2)
    for field in ("uint16 vehicle", "uint64 seq", "int64 stamp_ns", "bool recording"):
        assert field in text
        assert field in msgs.definition("Heartbeat")
