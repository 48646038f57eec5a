"""Figures of a sweep table: a metric over one axis (curves) or two axes (heatmap).

Built on a :class:`~matplotlib.figure.Figure` of its own with the Agg canvas; never pyplot.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from platoonlab.errors import InputError
from platoonlab.sweep.evaluate import label

DPI = 120
"""Resolution of the figure when saved [dots per inch]."""


def _coordinates(values: pd.Index) -> tuple[np.ndarray, list[str] | None]:
    """Heatmap coordinates of an axis' values: the numbers themselves, or for true/false
    and string axes (``safety.enabled``, ``controller.kind``) the positions 0, 1, ... with
    the values as tick labels."""
    if pd.api.types.is_bool_dtype(values) or not pd.api.types.is_numeric_dtype(values):
        return np.arange(len(values), dtype=float), [str(v).lower() for v in values]
    return values.to_numpy(dtype=float), None


def plot_sweep(frame: pd.DataFrame, *, metric: str, x: str, y: str | None = None) -> Figure:
    """Mean of ``metric`` over the Monte-Carlo repetitions against ``x`` (curve with ± 1
    standard deviation), or over ``x`` and ``y`` (heatmap); nothing is written."""
    for col in (metric, x, *([y] if y else [])):
        if col not in frame.columns:
            known = ", ".join(c for c in frame.columns if not c.startswith("run_"))
            raise InputError(f"plot: no column {col!r} in the sweep results (have: {known})")
    data = frame[frame[metric].notna()]
    fig = Figure(figsize=(7.0, 4.5), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    if y is None:
        grouped = data.groupby(x)[metric]
        mean, std = grouped.mean(), grouped.std().fillna(0.0)
        ax.plot(mean.index, mean.to_numpy(), marker="o", label=f"mean of {metric}")
        if (grouped.count() > 1).any():
            ax.fill_between(
                mean.index, mean - std, mean + std, alpha=0.25, label="± 1 std (repetitions)"
            )
        ax.set_xlabel(label(x))
        ax.set_ylabel(label(metric))
        ax.grid(True, alpha=0.3)
        ax.legend()
    else:
        table = data.pivot_table(index=y, columns=x, values=metric, aggfunc="mean")
        xs, x_ticks = _coordinates(table.columns)
        ys, y_ticks = _coordinates(table.index)
        mesh = ax.pcolormesh(xs, ys, table.to_numpy(dtype=float), shading="nearest")
        fig.colorbar(mesh, ax=ax, label=f"mean of {label(metric)}")
        if x_ticks is not None:
            ax.set_xticks(xs, x_ticks)
        if y_ticks is not None:
            ax.set_yticks(ys, y_ticks)
        ax.set_xlabel(label(x))
        ax.set_ylabel(label(y))
        if np.isnan(table.to_numpy(dtype=float)).any():
            ax.set_facecolor("0.85")
    reps = int(data.groupby([x] + ([y] if y else [])).size().max()) if len(data) else 0
    ax.set_title(f"{metric}: {len(data)} runs, {reps} per point")
    return fig
