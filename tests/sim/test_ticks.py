"""The loops' ticks stay on their grid over long runs (``platoonlab.step.stages.due``)."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.step import stages


@pytest.mark.parametrize(
    ("period", "dt"), [(0.02, 0.01), (0.1, 0.01), (0.1, 0.001), (1 / 30, 0.001)]
)
def test_a_loop_ticks_every_period_for_an_hour(period: float, dt: float) -> None:
    # A tick at every step k with k dt on the grid n period, and nowhere else, for 3600 s:
    # adding `period` to the next tick instead drifted by more than the EPS dt tolerance and
    # slipped the 50 Hz low level one step behind at t = 163.88 s (dt = 0.01).
    due = stages.due.py_func
    steps = round(3600.0 / dt)
    next_t = 0.0
    ticks = []
    for k in range(steps):
        tick, next_t = due(k * dt, next_t, period, dt)
        if tick:
            ticks.append(k)
    ratio = period / dt
    expected = np.ceil(np.arange(0, steps * dt / period - 1e-9) * ratio - 1e-6).astype(int)
    np.testing.assert_array_equal(np.array(ticks), expected[expected < steps])
