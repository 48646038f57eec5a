"""map: the design point is marked, the shading's criterion is named, and only classes that
occur on the map have legend entries."""

from __future__ import annotations

from pathlib import Path

from figcheck import legend_labels
from matplotlib.lines import Line2D

from platoonlab import load_config
from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.maps import parse_axis, stability_map
from platoonlab.plot.maps import plot_map

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def _map(x: str, y: str) -> tuple[object, list[str]]:
    smap = stability_map(
        load_config(PAPER), parse_axis(x), parse_axis(y, "--y"), criterion=StringCriterion.PAPER
    )
    fig = plot_map(smap)
    return fig, legend_labels(fig.axes[0])


def test_design_point_and_criterion_in_the_legend() -> None:
    fig, labels = _map("controller.kp=0.01:0.5:21", "controller.kv=0:2:21")
    stars = [
        line
        for line in fig.axes[0].get_lines()  # type: ignore[attr-defined]
        if isinstance(line, Line2D) and line.get_marker() == "*"
    ]
    assert len(stars) == 1
    assert list(stars[0].get_xdata()) == [0.1]  # the table's kp
    assert list(stars[0].get_ydata()) == [0.61]  # the table's kv
    assert "Design point (kp = 0.1, kv = 0.61)" in labels
    assert any(label.startswith("paper's spec. met: ‖H_l‖∞ ≤ 1/r_i, r_i = 2") for label in labels)
    assert not any("string stable" in label for label in labels)  # analyze's word, not this
    # the other criteria stay visible, each with its definition
    assert any(label.startswith("error holds inside (‖E_i/E_(i−1)‖∞ ≤ 1") for label in labels)
    assert any(label.startswith("position holds inside (‖P_i/P_(i−1)‖∞ ≤ 1") for label in labels)


def test_the_default_shading_is_analyzes_criterion() -> None:
    smap = stability_map(
        load_config(PAPER),
        parse_axis("controller.kp=0.01:0.5:11"),
        parse_axis("controller.kv=0:2:11", "--y"),
    )
    assert smap.criterion is StringCriterion.ERROR
    labels = legend_labels(plot_map(smap).axes[0])
    assert any(label.startswith("error holds: ‖E_i/E_(i−1)‖∞ ≤ 1") for label in labels)
    assert any(label.startswith("paper holds inside (‖H_l‖∞ ≤ 1/r_i") for label in labels)
    assert "criterion error" in plot_map(smap).axes[0].get_title()


def test_classes_absent_from_the_map_have_no_legend_entry() -> None:
    met = "paper's spec. met"
    fails = "paper's spec. fails"
    unstable = "internally unstable (exact)"
    # small delays, long headways: every point stable and meeting the specification
    _, labels = _map("comms.delay=0:0.04:5", "spacing.headway=1.5:2.5:5")
    assert any(label.startswith(met) for label in labels)
    assert not any(label.startswith(fails) for label in labels)
    assert unstable not in labels
    # low kv: every point stable, none meets the specification
    _, labels = _map("controller.kp=0.05:0.2:6", "controller.kv=0.3:0.5:6")
    assert not any(label.startswith(met) for label in labels)
    assert any(label.startswith(fails) for label in labels)
    assert unstable not in labels
    # delays up to 2 s, beyond the exact delay margin 1.154 s: all three classes
    _, labels = _map("comms.delay=0:2:6", "spacing.headway=0.5:1:6")
    assert any(label.startswith(met) for label in labels)
    assert any(label.startswith(fails) for label in labels)
    assert unstable in labels


def test_design_point_outside_the_grid_is_said_so() -> None:
    _, labels = _map("controller.kp=0.2:0.5:6", "controller.kv=0.3:0.5:6")
    assert "Design point (kp = 0.1, kv = 0.61, outside the map)" in labels
