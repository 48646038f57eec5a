"""The stability-map figure: where the chosen string criterion holds, the boundaries of the
other criteria, the internal-stability boundary, the sufficient-condition region, for
headway × delay the h_min curve, and the config's own design point.

The shading is the map's criterion (``map --criterion``, :mod:`platoonlab.analysis.criteria`),
named in the title, the legend and the colour bar; each other criterion that applies is a
boundary line whose legend entry gives its definition and the share of the map where it
holds, so the definitions that disagree are seen side by side. Legend entries for the
shading appear only for the classes present on the map.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

if TYPE_CHECKING:
    from platoonlab.analysis.maps import Axis, StabilityMap

DPI = 120
"""Resolution of the figure when saved [dots per inch]."""

SPEC_MET = "#9ecae1"  # the specification holds
UNSTABLE = "0.55"  # internally unstable (masked points show the axes' face colour)
DESIGN = "Design point"  # label prefix of the config's own point


def design_value(smap: StabilityMap, axis: Axis) -> float | None:
    """The config's own value at ``axis.path`` (e.g. ``controller.kp``), if it has one."""
    node: Any = smap.config.to_dict()
    for part in axis.path.split("."):
        if not isinstance(node, dict) or part not in node:
            return None
        node = node[part]
    return float(node) if isinstance(node, int | float) and not isinstance(node, bool) else None


SHORT: dict[str, str] = {
    "error": "‖E_i/E_(i−1)‖∞ ≤ 1, i ≥ 2",
    "position": "‖P_i/P_(i−1)‖∞ ≤ 1, i ≥ 1",
    "paper": "‖H_l‖∞ ≤ 1/r_i",
    "all": "error, position and paper together",
}
"""Each criterion's definition as the legend writes it (:data:`criteria.DEFINITIONS`)."""

OTHERS: dict[str, tuple[str, str]] = {
    "error": ("darkorange", "-"),
    "position": ("navy", "-."),
    "paper": ("crimson", ":"),
}
"""Colour and line style of each other criterion's boundary."""


def _spec_label(smap: StabilityMap) -> str:
    crit = smap.criterion.value
    if crit == "paper":
        rs = ", ".join(str(r) for r in smap.r)
        return f"paper's spec. met: ‖H_l‖∞ ≤ 1/r_i, r_i = {rs} (exact norms)"
    return f"{crit} holds: {SHORT[crit]} (exact)"


def _fails_label(smap: StabilityMap) -> str:
    if smap.criterion.value == "paper":
        return "paper's spec. fails (colour: excess over 1/r_i)"
    return f"{smap.criterion.value} fails (colour: relative excess of the norm)"


def _margin_label(smap: StabilityMap) -> str:
    return f"margin of {smap.criterion.value}: 1 − norm/bound ({SHORT[smap.criterion.value]})"


def _others(ax: Any, smap: StabilityMap) -> list[Line2D | Patch]:
    """The boundary of every other applicable criterion, with the share where it holds."""
    x, y = smap.x.values, smap.y.values
    chosen = smap.criterion.value
    handles: list[Line2D | Patch] = []
    for crit in smap.applicable:
        name = crit.value
        if name == chosen or name not in OTHERS:
            continue
        holds = smap.holds(crit)
        color, style = OTHERS[name]
        if holds.any() and not holds.all():
            ax.contour(
                x, y, holds.astype(float), levels=[0.5], colors=color, linestyles=style,
                linewidths=1.6,
            )  # fmt: skip
        share = 100 * float(holds.mean())
        handles.append(
            Line2D(
                [], [], color=color, ls=style, lw=1.6,
                label=f"{name} holds inside ({SHORT[name]}; {share:.0f}% of the map)",
            )
        )  # fmt: skip
    return handles


def plot_map(smap: StabilityMap) -> Figure:
    """Draw ``smap`` on a new figure (nothing is written; :func:`platoonlab.plot.save`)."""
    x, y = smap.x.values, smap.y.values
    fig = Figure(figsize=(7.5, 5.8), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # Relative margins 1 - norm/bound: >= 0 where the criterion holds (0 for position and
    # paper, whose ratios are 1 at ω = 0), negative values the relative excess over the bound.
    margin = np.ma.masked_invalid(smap.string_margin)
    mesh = ax.pcolormesh(x, y, margin, shading="nearest", cmap="magma", vmin=-1.0, vmax=0.0)
    fig.colorbar(mesh, ax=ax, extend="min", label=_margin_label(smap))
    met = smap.string_stable
    stable = np.asarray(smap.internally_stable, dtype=bool)
    ax.pcolormesh(
        x,
        y,
        np.ma.masked_where(~met, np.ones_like(smap.string_margin)),
        shading="nearest",
        cmap=ListedColormap([SPEC_MET]),
    )
    ax.set_facecolor(UNSTABLE)
    handles: list[Line2D | Patch] = []
    if met.any():
        handles.append(Patch(facecolor=SPEC_MET, label=_spec_label(smap)))
    if (stable & ~met).any():
        handles.append(Patch(facecolor=mesh.cmap(0.7), label=_fails_label(smap)))
    if (~stable).any():
        handles.append(Patch(facecolor=UNSTABLE, label="internally unstable (exact)"))
    if smap.sufficient.any():
        ax.contourf(
            x,
            y,
            smap.sufficient.astype(float),
            levels=[0.5, 1.5],
            colors="none",
            hatches=["//"],
        )
        ax.contour(x, y, smap.sufficient.astype(float), levels=[0.5], colors="g", linewidths=1.5)
        handles.append(
            Patch(
                facecolor="none", edgecolor="g", hatch="//", label="Theorem 1 + 2 sufficient region"
            )
        )
    handles.extend(_others(ax, smap))
    curve = smap.h_min_curve()
    if curve is not None:
        delays, hmin = curve
        if smap.x.symbol == "delay":
            ax.plot(delays, hmin, "m--", lw=2)
        else:
            ax.plot(hmin, delays, "m--", lw=2)
        handles.append(Line2D([], [], color="m", ls="--", lw=2, label="h_min (eq. hmin_criteria)"))
    dx, dy = design_value(smap, smap.x), design_value(smap, smap.y)
    if dx is not None and dy is not None:
        inside = min(x[0], x[-1]) <= dx <= max(x[0], x[-1]) and min(y[0], y[-1]) <= dy <= max(
            y[0], y[-1]
        )
        where = "" if inside else ", outside the map"
        (point,) = ax.plot(
            [dx],
            [dy],
            ls="none",
            marker="*",
            ms=16,
            mfc="white",
            mec="black",
            mew=1.2,
            zorder=5,
            label=f"{DESIGN} ({smap.x.symbol} = {dx:g}, {smap.y.symbol} = {dy:g}{where})",
        )
        handles.append(point)
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set_xlabel(smap.x.label)
    ax.set_ylabel(smap.y.label)
    name = smap.config.source.name if smap.config.source else "config"
    law = "" if smap.config.controller.kind == "linear" else " (its linearisation)"
    scope = (
        f", r_i = {', '.join(str(r) for r in smap.r)}"
        if smap.criterion.value == "paper"
        else ", every follower"
    )
    shading = (
        f"shading: criterion {smap.criterion.value}{law}: {SHORT[smap.criterion.value]}{scope}"
    )
    ax.set_title(
        f"Stability map of {name} ({smap.method}, {x.size}×{y.size})\n{shading}",
        fontsize=9.5,
    )
    ax.legend(handles=handles, loc="upper right", fontsize=7.5, framealpha=0.9)
    return fig
