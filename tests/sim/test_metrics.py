"""The run metrics' edge cases (platoonlab.sim.metrics)."""

from __future__ import annotations

import numpy as np

from platoonlab.sim.metrics import NORM_FLOOR, amplification


def test_a_ratio_over_an_undisturbed_follower_is_not_given() -> None:
    # a follower at constant speed has an error norm of round-off size (1e-12 here, as a
    # maneuver run's first follower has); 0.2 / 1e-12 is no amplification
    norms = np.array([np.nan, 1e-12, 0.2, 0.1, 0.0, 0.05])
    assert amplification(norms) == [None, 0.5, 0.0, None]


def test_the_floor_is_below_any_disturbance_worth_a_ratio() -> None:
    norms = np.array([np.nan, 10 * NORM_FLOOR, 20 * NORM_FLOOR])
    assert amplification(norms) == [2.0]
