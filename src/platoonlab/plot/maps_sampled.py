"""The figure of a rate/loss map (:mod:`platoonlab.analysis.map_sampled`): classes shaded
by the sampled verdicts, the mean-square boundaries drawn over them, the config's own point.

Shading (legend names each criterion): internally unstable (spectral radius >= 1); stable
but the shaded sampled string criterion fails; the criterion holds. With a loss axis the
cells that are not mean-square stable (ρ₂ >= 1) are cross-hatched and the mean-square
string-stable ones hatched, on the same cells as the shading (no interpolation between
grid points: a verdict is a point's).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from platoonlab.plot.maps import DESIGN, DPI, SHORT, UNSTABLE, design_value

if TYPE_CHECKING:
    from matplotlib.axes import Axes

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
    xe, ye = _edges(x), _edges(y)
    if smap.ms_stable is not None and smap.ms_string_stable is not None:
        unstable = ~smap.ms_stable
        if unstable.any():
            _hatch_cells(ax, xe, ye, unstable, "xx", MS_COLOR)
            share = 100 * float(unstable.mean())
            label = f"not mean-square stable: ρ₂ ≥ 1 ({share:.0f}% of the map)"
            handles.append(Patch(facecolor="none", edgecolor=MS_COLOR, hatch="xx", label=label))
        else:
            handles.append(Patch(facecolor="none", edgecolor="none",
                                 label="mean-square stable everywhere: ρ₂ < 1"))  # fmt: skip
        mss = smap.ms_string_stable
        _hatch_cells(ax, xe, ye, mss, "//", MS_STRING_COLOR)
        share = 100 * float(mss.mean())
        handles.append(
            Patch(facecolor="none", edgecolor=MS_STRING_COLOR, hatch="//",
                  label=f"ms string stable: sup √(E|e_i|²/E|e_(i−1)|²) ≤ 1, i ≥ 2"
                  f" ({share:.0f}% of the map)")
        )  # fmt: skip
    dx, dy = design_value(smap, smap.x), design_value(smap, smap.y)
    if dx is not None and dy is not None:
        (point,) = ax.plot(
            [dx], [dy], ls="none", marker="*", ms=16, mfc="white", mec="black", mew=1.2,
            zorder=5, label=f"{DESIGN} ({smap.x.path} = {dx:g}, {smap.y.path} = {dy:g})",
        )  # fmt: skip
        handles.append(point)
    ax.set_xlim(xe[0], xe[-1])  # whole cells: the end points and the star stay inside
    ax.set_ylim(ye[0], ye[-1])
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


def _edges(v: np.ndarray) -> np.ndarray:
    """Cell edges around the grid values ``v`` (midpoints; half a step beyond the ends, not
    below 0 when the axis starts at or above 0)."""
    if v.size == 1:
        half = 0.5 * (abs(float(v[0])) or 1.0)
        return np.array([v[0] - half, v[0] + half])
    mid = 0.5 * (v[1:] + v[:-1])
    low = v[0] - (mid[0] - v[0])
    low = max(low, 0.0) if v[0] >= 0 else low  # rates and losses: no negative values drawn
    return np.concatenate(([low], mid, [v[-1] + (v[-1] - mid[-1])]))


def _hatch_cells(ax: Axes, xe: np.ndarray, ye: np.ndarray, mask: np.ndarray, hatch: str,
                 color: str) -> None:  # fmt: skip
    """Hatch the grid cells where ``mask`` (rows y, columns x) holds, on cell edges."""
    for iy, ix in zip(*np.nonzero(mask), strict=True):
        ax.add_patch(
            Rectangle((xe[ix], ye[iy]), xe[ix + 1] - xe[ix], ye[iy + 1] - ye[iy],
                      facecolor="none", edgecolor=color, hatch=hatch, lw=0, zorder=3)
        )  # fmt: skip
