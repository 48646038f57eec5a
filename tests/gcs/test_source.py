"""Parsing the page's commands: every bad field is named, nothing half-parsed gets through."""

from __future__ import annotations

import math

import pytest

from platoonlab.errors import InputError
from platoonlab.gcs.source import Command, parse


def test_a_plain_command_defaults_to_every_vehicle() -> None:
    assert parse({"command": "estop"}) == Command("estop", -1)


def test_gains_from_the_form_arrive_as_text_and_become_numbers() -> None:
    cmd = parse({"command": "set_gains", "target": 2, "gains": {"kp": "0.2", "kv": 0.6}})
    assert cmd.gains == {"kp": 0.2, "kv": 0.6}
    assert cmd.target == 2
    assert math.isnan(cmd.value)


def test_non_finite_gains_are_numbers_for_the_source_to_refuse() -> None:
    # the live source refuses them with the reason (422): gcs.gains.check_gains
    cmd = parse({"command": "set_gains", "gains": {"kp": "nan", "ka": math.inf}})
    assert math.isnan(cmd.gains["kp"])
    assert cmd.gains["ka"] == math.inf


@pytest.mark.parametrize(
    ("body", "field"),
    [
        ([], "command"),
        ({"command": "explode"}, "command"),
        ({"command": "estop", "extra": 1}, "command"),
        ({"command": "estop", "target": -2}, "target"),
        ({"command": "estop", "target": True}, "target"),
        ({"command": "set_gains", "gains": {"kp": "abc"}}, "gains.kp"),
        ({"command": "speed", "value": "nan"}, "value"),
        ({"command": "set_gains", "gains": {}}, "gains"),
        ({"command": "set_gains", "gains": [1]}, "gains"),
        ({"command": "speed", "value": "fast"}, "value"),
    ],
)
def test_bad_commands_name_the_field(body: object, field: str) -> None:
    with pytest.raises(InputError) as info:
        parse(body)
    assert str(info.value).startswith(f"{field}:")
