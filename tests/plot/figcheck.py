"""Helpers of the figure tests: what a figure shows, read from its artists (not pixels)."""

from __future__ import annotations

from matplotlib.axes import Axes
from matplotlib.figure import Figure


def legend_labels(where: Axes | Figure) -> list[str]:
    """The texts of the legend of an axes, or of every figure-level legend."""
    legends = [where.get_legend()] if isinstance(where, Axes) else list(where.legends)
    return [t.get_text() for leg in legends if leg is not None for t in leg.get_texts()]


def colorbar_labels(fig: Figure) -> list[str]:
    """The labels of the figure's colourbars."""
    return [ax.get_ylabel() for ax in fig.axes if getattr(ax, "_colorbar", None) is not None]
