"""The fusion node's Kalman filter against closed-form motion."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.runtime.fusion import Fusion, KalmanFilter, kf_step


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


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.sampled_from([2, 3]),
    q=st.floats(1e-3, 10.0),
    steps=st.integers(1, 40),
)
def test_the_compiled_step_is_the_numpy_filter(seed: int, n: int, q: float, steps: int) -> None:
    # Same equations, different order of operations: agreement to rounding. Each step has
    # O(n^3) operations on values of order |P| and |x|, so a relative 1e-9 over <= 40 steps
    # leaves a wide margin over the 1e-16 per operation of float64.
    rng = np.random.default_rng(seed)
    m = n if n == 3 else 1
    H = np.eye(n)[:m]
    ref = KalmanFilter(n, q, rng.normal(size=n), np.eye(n), initialised=True)
    x, P = ref.x.copy(), ref.P.copy()
    for _ in range(steps):
        dt = float(rng.uniform(0.0, 0.1))
        z = rng.normal(size=m)
        std = rng.uniform(1e-3, 1.0, size=m)
        ref.predict(dt)
        ref.update(z, H, std)
        kf_step(x, P, dt, q, z, std**2)
        scale = 1.0 + np.abs(ref.x).max() + np.abs(ref.P).max()
        assert np.abs(x - ref.x).max() <= 1e-9 * scale
        assert np.abs(P - ref.P).max() <= 1e-9 * scale
