"""Vehicle colours shared by the figures: the default cycle for a few vehicles, a colormap
with a colourbar for many.

Matplotlib's default cycle has 10 colours, so an eleventh vehicle would repeat the first,
and a legend of hundreds of vehicles runs off the figure. Up to :data:`MANY` vehicles each
gets its cycle colour ``C{i}`` (vehicle ``i`` keeps one colour in every figure) and a
legend entry; above, vehicles are coloured along :data:`CMAP` by their index, the figure
gets a colourbar labelled "vehicle i" and its legend keeps only the entries that are not
vehicles (bounds, line styles, events).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

MANY = 10
"""Vehicles 0..MANY-1 have distinct cycle colours (the default cycle's length)."""

CMAP = "viridis"
"""Colormap of the vehicles when there are more than :data:`MANY`."""

LEADER = "black"
"""The leader's colour in a figure with a colormap (it is outside the followers' range)."""


@dataclass(frozen=True)
class Palette:
    """Colours of vehicle indices; ``mappable`` is set when a colormap is used."""

    indices: tuple[int, ...]
    mappable: ScalarMappable | None

    @property
    def many(self) -> bool:
        """Whether the vehicles are coloured along a colormap (no legend entry each)."""
        return self.mappable is not None

    def color(self, i: int) -> Any:
        """Colour of vehicle ``i`` (the leader, 0, is :data:`LEADER` on a colormap)."""
        if self.mappable is None:
            return f"C{i}"
        if i == 0 and 0 not in self.indices:
            return LEADER
        return rgba(self.mappable, i)

    def label(self, text: str) -> str | None:
        """``text`` as a legend label when vehicles get legend entries, else ``None``
        (matplotlib then leaves the curve out of the legend)."""
        return None if self.many else text

    def colorbar(self, fig: Figure, ax: Any, label: str = "vehicle i") -> None:
        """The colourbar of the vehicle indices beside ``ax`` (nothing for a few vehicles)."""
        if self.mappable is not None:
            fig.colorbar(self.mappable, ax=ax, label=label)


def ramp(lo: float, hi: float) -> ScalarMappable:
    """A :data:`CMAP` mappable over ``[lo, hi]`` (widened to ``[lo, lo + 1]`` if empty)."""
    mappable = ScalarMappable(norm=Normalize(vmin=lo, vmax=max(hi, lo + 1)), cmap=CMAP)
    mappable.set_array([])
    return mappable


def rgba(mappable: ScalarMappable, value: float) -> tuple[float, ...]:
    """The colour of ``value`` on ``mappable``."""
    return tuple(float(c) for c in mappable.to_rgba(np.array([value], dtype=float))[0])


def palette(indices: Sequence[int]) -> Palette:
    """Colours for the vehicles ``indices`` (e.g. the followers 1..N-1): their cycle colours
    while all are below :data:`MANY`, else a colormap over them."""
    idx = tuple(int(i) for i in indices)
    if not idx or max(idx) < MANY:
        return Palette(idx, None)
    return Palette(idx, ramp(min(idx), max(idx)))
