"""The design figure: the feasible kp-kv region at the design's ka and h, both points marked."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

if TYPE_CHECKING:
    from platoonlab.analysis.design_region import RegionSlice

DPI = 150
"""Resolution of the figure when saved [dots per inch]."""


def plot_region(region: RegionSlice) -> Figure:
    """Draw ``region`` on a new :class:`~matplotlib.figure.Figure` (no pyplot state)."""
    fig = Figure(figsize=(7.0, 5.2), dpi=DPI, layout="constrained")
    ax = fig.add_subplot()
    code = np.where(region.feasible, 2, np.where(region.stable, 1, 0))
    cmap = ListedColormap(["0.55", "#fde0c5", "#9ecae1"])
    ax.pcolormesh(region.kp, region.kv, code, shading="nearest", cmap=cmap, vmin=0, vmax=2)
    ax.set_xscale("log")
    d, o = region.design, region.original
    ax.plot([d.kp], [d.kv], marker="*", ms=16, color="k", ls="none")
    ax.plot([o.kp], [o.kv], marker="o", ms=9, mfc="none", mec="r", mew=2, ls="none")
    handles = [
        Patch(facecolor="#9ecae1", label=f"meets the request ({region.criterion.value}), exact"),
        Patch(facecolor="#fde0c5", label="internally stable, request not met"),
        Patch(facecolor="0.55", label="internally unstable"),
        Line2D([], [], marker="*", ms=12, color="k", ls="none",
               label=f"design ({d.kp:.4g}, {d.kv:.4g}, {d.ka:.4g}), h = {d.h:.3g} s"),
        Line2D([], [], marker="o", ms=8, mfc="none", mec="r", mew=2, ls="none",
               label=f"original ({o.kp:.4g}, {o.kv:.4g}, {o.ka:.4g}), h = {o.h:.3g} s"),
    ]  # fmt: skip
    ax.legend(handles=handles, loc="lower right", fontsize=8, framealpha=0.9)
    ax.set_xlabel("controller.kp [1/s²]")
    ax.set_ylabel("controller.kv [1/s]")
    ax.set_title(f"Feasible gains at ka = {region.ka:.4g}, h = {region.h:.3g} s")
    return fig
