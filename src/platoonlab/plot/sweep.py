"""Figures of a sweep table: a metric over one axis (curves) or two axes (heatmap)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from platoonlab.errors import InputError
from platoonlab.sweep.evaluate import label


def plot_sweep(
    frame: pd.DataFrame, *, metric: str, x: str, y: str | None = None, path: Path
) -> Path:
    """Mean of ``metric`` over the Monte-Carlo repetitions against ``x`` (and ``y``)."""
    for col in (metric, x, *([y] if y else [])):
        if col not in frame.columns:
            known = ", ".join(c for c in frame.columns if not c.startswith("run_"))
            raise InputError(f"plot: no column {col!r} in the sweep results (have: {known})")
    data = frame[frame[metric].notna()]
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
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
        xs, ys = table.columns.to_numpy(dtype=float), table.index.to_numpy(dtype=float)
        mesh = ax.pcolormesh(xs, ys, table.to_numpy(dtype=float), shading="nearest")
        fig.colorbar(mesh, ax=ax, label=f"mean of {label(metric)}")
        ax.set_xlabel(label(x))
        ax.set_ylabel(label(y))
        if np.isnan(table.to_numpy(dtype=float)).any():
            ax.set_facecolor("0.85")
    reps = int(data.groupby([x] + ([y] if y else [])).size().max()) if len(data) else 0
    ax.set_title(f"{metric}: {len(data)} runs, {reps} per point")
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path
