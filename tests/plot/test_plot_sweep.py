"""The sweep heatmap takes true/false and string axes as categories, numbers as numbers."""

from __future__ import annotations

import numpy as np
import pandas as pd

from platoonlab.plot.sweep import plot_sweep


def test_categorical_axes_get_their_values_as_ticks() -> None:
    rows = [
        {"controller.kind": kind, "safety.enabled": on, "min_gap": gap}
        for kind, on, gap in [
            ("linear", True, 0.4),
            ("linear", False, -0.01),
            ("acc", True, 0.5),
            ("acc", False, 0.3),
        ]
    ]
    fig = plot_sweep(pd.DataFrame(rows), metric="min_gap", x="controller.kind", y="safety.enabled")
    ax = fig.axes[0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["acc", "linear"]
    assert [t.get_text() for t in ax.get_yticklabels()] == ["false", "true"]
    mesh = ax.collections[0]
    assert np.allclose(np.asarray(mesh.get_array()).reshape(2, 2), [[0.3, -0.01], [0.5, 0.4]])


def test_numeric_axes_keep_their_values() -> None:
    frame = pd.DataFrame(
        {"comms.loss": [0.0, 0.0, 0.5, 0.5], "comms.delay": [0.1, 0.2, 0.1, 0.2], "m": [1, 2, 3, 4]}
    )
    ax = plot_sweep(frame, metric="m", x="comms.loss", y="comms.delay").axes[0]
    lo, hi = ax.get_xlim()
    assert lo < 0.0
    assert hi > 0.5
