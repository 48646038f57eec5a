"""The figure of a maneuver run: lane-aware gaps and lanes, the protocol's messages marked.

``maneuvers.png`` (drawn by :meth:`~platoonlab.sim.result.SimulationResult.plot` when the
run has ``[[maneuvers]]``): the top panel is each slot's gap to the nearest vehicle ahead
in its own lane [m], drawn while the slot is in lane 0 (a joiner's gap starts when it has
merged, a leaver's ends when it has left), the intruders' gaps in black; the bottom panel
is each slot's and intruder's lane. Every protocol message is a vertical line labelled
with its code and ``sender -> receiver`` (``all`` for a broadcast). Nothing is written.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from platoonlab.plot.colors import palette

if TYPE_CHECKING:
    from platoonlab.sim.result import SimulationResult

DPI = 120
"""Resolution when saved [dots per inch]."""


GROUP = 1.0
"""[s] messages closer than this share one label."""


def _labels(events: list[dict[str, Any]]) -> list[tuple[float, str]]:
    """The messages as (time, label) with those within :data:`GROUP` of the first of a
    group joined, so close codes do not print over each other."""
    out: list[tuple[float, list[str]]] = []
    for ev in events:
        to = "all" if ev["receiver"] < 0 else str(ev["receiver"])
        text = f"{ev['code']} {ev['sender']}→{to}"
        if out and ev["t"] - out[-1][0] < GROUP:
            out[-1][1].append(text)
        else:
            out.append((ev["t"], [text]))
    return [(t, " " + " | ".join(texts)) for t, texts in out]


def maneuver_figure(res: SimulationResult) -> Figure:
    """The figure described in the module docstring."""
    assert res.lanes is not None  # only drawn for maneuver runs
    fig = Figure(figsize=(9.0, 7.0), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    gap_ax, lane_ax = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1))
    pal = palette(range(1, res.n))
    for i in range(1, res.n):
        g = np.where(res.lanes[:, i] == 0, res.gap[:, i], np.nan)
        gap_ax.plot(res.t, g, color=pal.color(i), label=pal.label(f"slot {i}"))
        lane_ax.step(res.t, res.lanes[:, i] + 0.03 * i, where="post", color=pal.color(i))
    tr = res.traffic
    if tr is not None:
        for c in range(tr.p.shape[1]):
            ahead = tr.follower[c] - 1
            in_lane = tr.lane[:, c] == 0
            g = np.where(
                in_lane, res.p[:, ahead] - res.config.vehicles[ahead].length - tr.p[:, c], np.nan
            )
            gap_ax.plot(res.t, g, color="black", linestyle="--", label=f"intruder {c}")
            lane = np.where(tr.lane[:, c] < 0, np.nan, tr.lane[:, c])
            lane_ax.step(res.t, lane - 0.05, where="post", color="black", linestyle="--")
    top = np.nanmax(np.where(res.lanes[:, 1:] == 0, res.gap[:, 1:], np.nan))
    for k, (t, text) in enumerate(_labels(res.maneuver_events)):
        for ax in (gap_ax, lane_ax):
            ax.axvline(t, color="grey", linestyle=":", linewidth=0.8)
        gap_ax.text(
            t, top * (1.0 - 0.04 * (k % 3)), text, rotation=90, va="top", ha="right",
            fontsize=7, color="dimgrey",
        )  # fmt: skip
    for ev in res.collisions:
        gap_ax.axvline(ev["t"], color="red", linestyle="-", linewidth=1.0)
    gap_ax.set_ylabel("gap ahead in the lane [m]")
    gap_ax.set_title("Lane-aware gaps, maneuver messages marked")
    gap_ax.grid(True, alpha=0.3)
    lane_ax.set_yticks([0, 1], ["lane 0", "lane 1"])
    lane_ax.set_ylim(-0.4, 1.5)
    lane_ax.set_xlabel("time t [s]")
    lane_ax.grid(True, alpha=0.3)
    handles, labels = gap_ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", frameon=False)
    return fig
