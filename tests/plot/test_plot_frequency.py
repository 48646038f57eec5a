"""analyze --plot: every distinct r_i in the |H_l| panel, curves named by l and r_i, and a
colourbar instead of a legend for many vehicles."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from figcheck import colorbar_labels, legend_labels
from matplotlib.figure import Figure

from platoonlab import analyze, load_config
from platoonlab.analysis.report import Curves
from platoonlab.plot.frequency import HGroup, h_l_groups, plot_h_l, plot_ratios, plot_report

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def test_paper_h_l_panel_shows_vehicle_1_with_r_1_and_names_l() -> None:
    # Paper, table two_pf_parameters: r = 2, so r_1 = min(r, 1) = 1 for vehicle 1, whose
    # ||H_1||∞ = 1.0796 > 1 fails the specification; vehicles 2 and 3 have r_i = 2.
    report = analyze(load_config(PAPER))
    fig = plot_report(report)
    labels = legend_labels(fig.axes[0])
    assert "$|H_l|$, l=1 ($r_i$=1: vehicle 1)" in labels
    assert "$|H_l|$, l=1 ($r_i$=2: vehicles 2–3)" in labels
    assert "$|H_l|$, l=2 ($r_i$=2: vehicles 2–3)" in labels
    assert "bound $1/r_i$ = 1 ($r_i$=1)" in labels
    assert "bound $1/r_i$ = 0.5 ($r_i$=2)" in labels
    assert not any(label.startswith("$|H_1") for label in labels)  # not "vehicle 1"'s H
    # the drawn curve of vehicle 1 is the one above its bound 1 (peak 1.0796)
    groups = h_l_groups(report, report.curves().omega)
    assert [g.r for g in groups] == [1, 2]
    assert groups[0].vehicles == (1,)
    assert np.isclose(groups[0].mags.max(), 1.0796, atol=5e-4)
    assert colorbar_labels(fig) == []


def test_many_r_i_use_a_colormap_of_r_i() -> None:
    omega = np.geomspace(1e-2, 1e2, 50)
    groups = [
        HGroup(r=r, vehicles=(r,), mags=np.full((r, omega.size), 1.0 / r)) for r in range(1, 13)
    ]
    fig = Figure()
    ax = fig.add_subplot()
    plot_h_l(groups, omega, ax)
    assert colorbar_labels(fig) == ["$r_i$ (predecessors heard)"]
    labels = legend_labels(ax)
    assert len(labels) == 2
    assert sum(len(g.mags) for g in groups) == 78
    assert len(ax.get_lines()) >= 78 + 12  # every curve and bound is drawn


def _curves(vehicles: int) -> Curves:
    omega = np.geomspace(1e-2, 1e2, 40)
    return Curves(
        omega=omega,
        r=2,
        h_l=np.zeros((2, omega.size)),
        position_ratio=np.ones((vehicles - 1, omega.size)),
        spacing_ratio=np.full((vehicles - 2, omega.size), 0.5),
    )


def test_ratios_of_a_few_vehicles_have_one_legend_entry_each() -> None:
    fig = Figure()
    ax = fig.add_subplot()
    plot_ratios(_curves(4), ax)
    labels = legend_labels(ax)
    assert "$|P_1/P_0|$" in labels
    assert "$|E_3/E_2|$" in labels
    assert colorbar_labels(fig) == []
    # vehicle 2's two ratios share its colour
    lines = {str(line.get_label()): line.get_color() for line in ax.get_lines()}
    assert lines["$|P_2/P_1|$"] == lines["$|E_2/E_1|$"]


def test_ratios_of_500_vehicles_use_a_colourbar_and_a_short_legend() -> None:
    fig = Figure()
    ax = fig.add_subplot()
    plot_ratios(_curves(500), ax)
    assert colorbar_labels(fig) == ["vehicle i"]
    labels = legend_labels(ax)
    assert len(labels) == 3
    assert "bound 1" in labels
