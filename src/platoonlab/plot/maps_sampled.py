"""The figure of a rate/loss map (:mod:`platoonlab.analysis.map_sampled`): classes shaded
by the sampled verdicts, the mean-square boundaries drawn over them, the config's own point.

Shading (legend names each criterion): internally unstable (spectral radius >= 1); stable
but the shaded sampled string criterion fails; the criterion holds. With a loss axis the
mean-square stability boundary (ρ₂ = 1) is a solid line with the unstable side hatched,
and the mean-square string-stability region is outlined.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from platoonlab.plot.maps import DESIGN, DPI, SHORT, UNSTABLE, design_value

if TYPE_CHECKING:
    from platoonlab.analysis.maps import StabilityMap

FAILS = "#fdae6b"  # stable, the sampled string criterion fails
HOLDS = "#9ecae1"  # the sampled string criterion holds
MS_COLOR = "black"
MS_STRING_COLOR = "darkgreen"


def plot_sampled_map(smap: StabilityMap) -> Figure:
    """Draw the rate/loss map ``smap`` on a new figure (nothing is written)."""
    x, y = smap.x.values, smap.y.values
    fig = Figure(figsize=(7.5, 5.8), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    stable = np.asarray(smap.internally_stable, dtype=bool)
    holds = smap.string_stable
    classes = np.where(~stable, 0, np.where(holds, 2, 1)).astype(float)
    ax.pcolormesh(
        x, y, classes, shading="nearest", cmap=ListedColormap([UNSTABLE, FAILS, HOLDS]),
        vmin=-0.5, vmax=2.5,
    )  # fmt: skip
    crit = smap.criterion.value
    handles: list[Line2D | Patch] = []
    if holds.any():
        handles.append(Patch(facecolor=HOLDS, label=f"sampled {crit} holds: {SHORT[crit]}"))
    if (stable & ~holds).any():
        handles.append(Patch(facecolor=FAILS, label=f"sampled {crit} fails, internally stable"))
    if (~stable).any():
        handles.append(Patch(facecolor=UNSTABLE, label="internally unstable: spectral radius ≥ 1"))
    if smap.ms_stable is not None and smap.ms_string_stable is not None:
        ms = smap.ms_stable.astype(float)
        if (~smap.ms_stable).any():
            ax.contourf(x, y, ms, levels=[-0.5, 0.5], colors="none", hatches=["xx"])
            if smap.ms_stable.any():
                ax.contour(x, y, ms, levels=[0.5], colors=MS_COLOR, linewidths=1.8)
        share = 100 * float(smap.ms_stable.mean())
        handles.append(
            Patch(facecolor="none", edgecolor=MS_COLOR, hatch="xx",
                  label=f"not mean-square stable: ρ₂ ≥ 1 ({100 - share:.0f}% of the map)")
        )  # fmt: skip
        mss = smap.ms_string_stable.astype(float)
        if smap.ms_string_stable.any() and not smap.ms_string_stable.all():
            ax.contour(x, y, mss, levels=[0.5], colors=MS_STRING_COLOR, linestyles="--",
                       linewidths=1.8)  # fmt: skip
        share = 100 * float(smap.ms_string_stable.mean())
        handles.append(
            Line2D([], [], color=MS_STRING_COLOR, ls="--", lw=1.8,
                   label=f"ms string stable inside: sup √(E|e_i|²/E|e_(i−1)|²) ≤ 1"
                   f" ({share:.0f}% of the map)")
        )  # fmt: skip
    dx, dy = design_value(smap, smap.x), design_value(smap, smap.y)
    if dx is not None and dy is not None:
        (point,) = ax.plot(
            [dx], [dy], ls="none", marker="*", ms=16, mfc="white", mec="black", mew=1.2,
            zorder=5, label=f"{DESIGN} ({smap.x.path} = {dx:g}, {smap.y.path} = {dy:g})",
        )  # fmt: skip
        handles.append(point)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set_xlabel(smap.x.label)
    ax.set_ylabel(smap.y.label)
    name = smap.config.source.name if smap.config.source else "config"
    ax.set_title(
        f"Sampled stability map of {name} ({x.size}×{y.size})\nshading: sampled criterion"
        f" {crit}: {SHORT[crit]}, every follower, ω ≤ π/T_H",
        fontsize=9.5,
    )
    ax.legend(handles=handles, loc="upper right", fontsize=7.5, framealpha=0.9)
    return fig
