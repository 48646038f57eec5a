"""The stability-map figure: exact string-stability margin, internal-stability boundary,
the sufficient-condition region and, for headway × delay, the h_min curve."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

if TYPE_CHECKING:
    from platoonlab.analysis.maps import StabilityMap


def plot_map(smap: StabilityMap, path: str | Path | None = None) -> Figure:
    """Draw ``smap``; save it to ``path`` (atomically) when given."""
    x, y = smap.x.values, smap.y.values
    fig, ax = plt.subplots(figsize=(7.5, 5.5), layout="constrained")
    # |H_l(0)| = 1/r, so the margin 1/r - max||H_l||∞ is <= 0: 0 means string stable
    # (the peak is at ω = 0), negative values are the excess over the bound.
    bound = 1.0 / max(smap.r)
    margin = np.ma.masked_invalid(smap.string_margin)
    mesh = ax.pcolormesh(x, y, margin, shading="nearest", cmap="magma", vmin=-bound, vmax=0.0)
    fig.colorbar(mesh, ax=ax, extend="min", label="exact margin 1/r − max_l ‖H_l‖∞ (0: stable)")
    stable = np.ma.masked_where(~smap.string_stable, np.ones_like(smap.string_margin))
    ax.pcolormesh(x, y, stable, shading="nearest", cmap=ListedColormap(["#9ecae1"]))
    ax.set_facecolor("0.55")  # internally unstable points are masked: grey
    handles: list[Line2D | Patch] = [
        Patch(facecolor="#9ecae1", label="string stable, ‖H_l‖∞ ≤ 1/r (exact)"),
        Patch(facecolor="0.55", label="internally unstable (exact)"),
    ]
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
    curve = smap.h_min_curve()
    if curve is not None:
        delays, hmin = curve
        if smap.x.symbol == "delay":
            ax.plot(delays, hmin, "m--", lw=2)
        else:
            ax.plot(hmin, delays, "m--", lw=2)
        handles.append(Line2D([], [], color="m", ls="--", lw=2, label="h_min (eq. hmin_criteria)"))
    ax.set_xlim(x[0], x[-1])
    ax.set_ylim(y[0], y[-1])
    ax.set_xlabel(smap.x.label)
    ax.set_ylabel(smap.y.label)
    name = smap.config.source.name if smap.config.source else "config"
    rs = ", ".join(str(r) for r in smap.r)
    ax.set_title(f"Stability map of {name}: r_i = {rs} ({smap.method}, {x.size}×{y.size})")
    ax.legend(handles=handles, loc="upper right", fontsize=8, framealpha=0.9)
    if path is not None:
        target = Path(path)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.stem}.tmp{target.suffix}")
        fig.savefig(tmp, dpi=120)
        tmp.replace(target)
        plt.close(fig)
    return fig
