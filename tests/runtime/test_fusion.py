"""The fusion node's Kalman filter against closed-form motion."""

from __future__ import annotations

import math

import numpy as np
import pytest

from platoonlab.runtime.fusion import Fusion


def test_noise_free_constant_acceleration_is_tracked_exactly() -> None:
    # p = p0 + v0 t + a t^2 / 2 lies in the filter's model: the estimate stays on it.
    f = Fusion(speed_std=0.0, accel_std=0.0, gap_std=0.0)
    for k in range(200):
        t = 0.02 * k
        est = f.step(t, 1.0 + 0.5 * t + 0.1 * t * t, 0.5 + 0.2 * t, 0.2, 2.0 - 0.1 * t)
    assert est.p == pytest.approx(1.0 + 0.5 * t + 0.1 * t * t, abs=1e-3)
    assert est.v == pytest.approx(0.5 + 0.2 * t, abs=1e-3)
    assert est.gap_rate == pytest.approx(-0.1, abs=1e-2)


def test_noisy_speed_is_smoothed() -> None:
    rng = np.random.default_rng(0)
    f = Fusion(speed_std=0.1, accel_std=0.05, gap_std=0.05)
    err_raw, err_est = [], []
    for k in range(1000):
        t = 0.02 * k
        v = 1.0 + 0.1 * t
        z = v + 0.1 * rng.standard_normal()
        est = f.step(t, t + 0.05 * t * t, z, 0.1 + 0.05 * rng.standard_normal(), math.nan)
        if k > 100:
            err_raw.append(z - v)
            err_est.append(est.v - v)
    # The filter must beat the raw odometry speed (std 0.1 m/s) by a clear margin.
    assert np.std(err_est) < 0.5 * np.std(err_raw)
    assert math.isnan(est.gap)
