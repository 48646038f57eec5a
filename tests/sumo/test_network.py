"""Networks: netgenerate's straight road; bad files and unknown routes as one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.errors import InputError
from platoonlab.sumo.network import ROAD_EDGE, load_network, straight_road


def test_straight_road_has_the_requested_length_and_lanes(tmp_path: Path) -> None:
    net = straight_road(tmp_path, 1234.5, lanes=2)
    assert net.route == (ROAD_EDGE,)
    assert net.lanes == 2
    assert net.length == pytest.approx(1234.5, abs=1e-2)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("<net><edge", "not a valid network file (XML:"),
        ("<routes/>", "not a SUMO network (root element <routes>, need <net>)"),
        ("<net/>", "the network has no edges"),
    ],
)
def test_bad_network_file(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.net.xml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError) as info:
        load_network(path)
    assert message in str(info.value)
    assert str(info.value).startswith(str(path))
    assert "\n" not in str(info.value)


def test_missing_network_file(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="no such network file"):
        load_network(tmp_path / "none.net.xml")


def test_unknown_route_edge(tmp_path: Path) -> None:
    net = straight_road(tmp_path, 500.0)
    with pytest.raises(
        InputError, match=r"unknown edge 'nowhere' in the route \(edges: A0B0, B0A0\)"
    ):
        load_network(net.file, ("nowhere",))


def test_unconnected_route(tmp_path: Path) -> None:
    # netgenerate was told not to build turnarounds: A0B0 does not lead into B0A0.
    net = straight_road(tmp_path, 500.0)
    with pytest.raises(InputError, match="route edges 'A0B0' -> 'B0A0' are not connected"):
        load_network(net.file, ("A0B0", "B0A0"))
