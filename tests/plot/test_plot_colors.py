"""Vehicle colours: distinct cycle colours below MANY, a colormap from there on."""

from __future__ import annotations

from matplotlib.colors import to_hex

from platoonlab.plot.colors import LEADER, MANY, palette


def test_few_vehicles_keep_their_cycle_colour_and_legend_entry() -> None:
    pal = palette(range(1, MANY))
    assert not pal.many
    assert [pal.color(i) for i in (0, 1, MANY - 1)] == ["C0", "C1", f"C{MANY - 1}"]
    assert pal.label("vehicle 3") == "vehicle 3"


def test_many_vehicles_get_distinct_colormap_colours_and_no_legend_entry() -> None:
    pal = palette(range(1, 500))
    assert pal.many
    colours = {to_hex(pal.color(i)) for i in range(1, 500, 25)}
    assert len(colours) == len(range(1, 500, 25))  # no repetition every 10
    assert pal.color(0) == LEADER
    assert pal.label("vehicle 3") is None
