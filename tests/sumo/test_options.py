"""The ``[sumo]`` table: validated once, one line naming the dotted key."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from platoonlab.errors import ConfigError
from platoonlab.sumo import CutIn, HumanTraffic, sumo_options


def test_full_table(tmp_path: Path) -> None:
    opts = sumo_options(
        {"net": "road.net.xml", "route": ["E0", "E1"], "step_method": "euler",
         "driver": "plexe", "humans": {"vehicles": 3}, "cut_in": {"at": 5.0, "ahead_of": 2}},
        base_dir=tmp_path,
    )  # fmt: skip
    assert opts.net == tmp_path / "road.net.xml"
    assert opts.route == ("E0", "E1")
    assert opts.step_method == "euler"
    assert opts.driver == "plexe"
    assert opts.traffic.humans == HumanTraffic(vehicles=3)
    assert opts.traffic.cut_in == CutIn(at=5.0, ahead_of=2)
    assert opts.traffic.lanes == 2


def test_empty_table_is_the_default_road() -> None:
    opts = sumo_options({})
    assert opts.net is None
    assert opts.traffic.lanes == 1


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"nett": "x"}, "sumo.nett: unknown key"),
        ({"driver": "foo"}, "sumo.driver: must be one of platoonlab, plexe, got 'foo'"),
        ({"cut_in": {"at": 1.0, "ahead_of": 0}}, "sumo.cut_in.ahead_of: must be >= 1, got 0"),
        ({"cut_in": {"ahead_of": 1}}, "sumo.cut_in.at: required key is missing"),
        (
            {"step_method": "rk4"},
            "sumo.step_method: must be one of 'ballistic' or 'euler', got 'rk4'",
        ),
        ({"route": []}, "sumo.route: "),
    ],
)
def test_bad_table(data: dict[str, Any], message: str) -> None:
    with pytest.raises(ConfigError) as info:
        sumo_options(data)
    assert str(info.value).startswith(message)
    assert "\n" not in str(info.value)
