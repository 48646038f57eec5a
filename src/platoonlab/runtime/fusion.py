"""The fusion node: a Kalman filter on position, speed and acceleration.

State ``x = [p, v, a]`` with the constant-acceleration model ``x' = F x`` over a step
``dt`` (``F = [[1, dt, dt²/2], [0, 1, dt], [0, 0, 1]]``) driven by white jerk of spectral
density ``q`` [m²/s⁵] (the discrete ``Q`` of Bar-Shalom, Li & Kirubarajan, *Estimation
with Applications to Tracking and Navigation*, 2001, sec. 6.2.3). Measurements: odometry
(travelled distance [m] and speed [m/s]) and the IMU (acceleration [m/s²]), each with its
``[sensors]`` standard deviation. A second, two-state filter ``[gap, gap_rate]`` smooths
the range sensor for the ACC fallback. The step runs compiled (:func:`kf_step`); the
numpy :class:`KalmanFilter` methods are its reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from platoonlab.jit import njit

FloatArray = npt.NDArray[np.float64]

MIN_STD = 1e-3
"""Floor of every measurement standard deviation (noise-free sensors still get R > 0)."""


def _q(dt: float, q: float, n: int) -> FloatArray:
    # Discrete white-noise jerk (n = 3) or acceleration (n = 2) model.
    if n == 3:
        return q * np.array(
            [
                [dt**5 / 20, dt**4 / 8, dt**3 / 6],
                [dt**4 / 8, dt**3 / 3, dt**2 / 2],
                [dt**3 / 6, dt**2 / 2, dt],
            ]
        )
    return q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])


def _f(dt: float, n: int) -> FloatArray:
    if n == 3:
        return np.array([[1.0, dt, dt * dt / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    return np.array([[1.0, dt], [0.0, 1.0]])


@njit(cache=True)
def kf_step(
    x: FloatArray, P: FloatArray, dt: float, q: float, z: FloatArray, r: FloatArray
) -> None:
    """One predict-and-correct step of the chain-of-integrators filter, in place.

    ``x`` (n,), ``P`` (n, n): the state and its covariance; ``dt`` [s] (no prediction when
    <= 0); ``q``: the white-noise density of the highest derivative; ``z`` (m,), ``r`` (m,):
    measurements of the first ``m`` states (``H = I[:m]``) and their variances. The same
    equations as :meth:`KalmanFilter.predict` and :meth:`KalmanFilter.update` (``F``,
    ``Q`` as in :func:`_f`, :func:`_q`), compiled: the fusion node runs at 50 Hz in every
    vehicle process, where numpy's per-call cost on 3 x 3 matrices dominated.
    """
    n = x.shape[0]
    m = z.shape[0]
    if dt > 0.0:
        # F[i, j] = dt^(j-i) / (j-i)!; Q[i, j] = q dt^k / (a! b! k), a = n-1-i, b = n-1-j,
        # k = a + b + 1: the discrete white-noise model of any order (n = 3: _f, _q).
        F = np.eye(n)
        for i in range(n):
            term = 1.0
            for j in range(i + 1, n):
                term *= dt / (j - i)
                F[i, j] = term
        xn = F @ x
        Pn = F @ P @ F.T
        for i in range(n):
            for j in range(n):
                a = n - 1 - i
                b = n - 1 - j
                k = a + b + 1
                fa = 1.0
                for c in range(2, a + 1):
                    fa *= c
                fb = 1.0
                for c in range(2, b + 1):
                    fb *= c
                Pn[i, j] += q * dt**k / (fa * fb * k)
        x[:] = xn
        P[:, :] = Pn
    # S = H P H^T + R, K = P H^T S^-1, P <- (I - K H) P.
    S = P[:m, :m].copy()
    for i in range(m):
        S[i, i] += r[i]
    HP = P[:m, :].copy()
    Kt = np.linalg.solve(S, HP)  # (m, n): K^T
    innovation = z - x[:m]
    x += Kt.T @ innovation
    P[:, :] = P - Kt.T @ HP


@dataclass
class KalmanFilter:
    """Linear KF of a chain of integrators of order ``n`` (3: p, v, a; 2: gap, rate).

    The numpy reference of :func:`kf_step`; :class:`Fusion` uses it for the first fix only.
    """

    n: int
    q: float
    x: FloatArray
    P: FloatArray = field(default_factory=lambda: np.eye(3))
    initialised: bool = False

    def predict(self, dt: float) -> None:
        if dt <= 0:
            return
        F = _f(dt, self.n)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + _q(dt, self.q, self.n)

    def update(self, z: FloatArray, H: FloatArray, std: FloatArray) -> None:
        """Correct with measurements ``z = H x + noise`` of standard deviations ``std``."""
        R = np.diag(np.maximum(std, MIN_STD) ** 2)
        if not self.initialised:
            # First fix: take what is measured, keep the rest.
            for row, value in zip(H, z, strict=True):
                self.x[int(np.argmax(row))] = value
            self.P = np.eye(self.n) * float(np.max(np.maximum(std, MIN_STD) ** 2))
            self.initialised = True
            return
        S = H @ self.P @ H.T + R
        K = np.linalg.solve(S, H @ self.P).T
        self.x = self.x + K @ (z - H @ self.x)
        self.P = (np.eye(self.n) - K @ H) @ self.P


def warm_up() -> None:
    """Compile (or load from Numba's cache) :func:`kf_step` now: a vehicle process does it
    before its loops start, so that no 50 Hz tick waits for the compiler."""
    kf_step(np.zeros(2), np.eye(2), 0.02, 1.0, np.zeros(1), np.ones(1))


def _step(kf: KalmanFilter, dt: float, z: FloatArray, std: FloatArray, H: FloatArray) -> None:
    """Predict over ``dt`` and correct with ``z``: the first fix in Python, then compiled."""
    if not kf.initialised:
        kf.predict(dt)
        kf.update(z, H, std)
        return
    kf_step(kf.x, kf.P, dt, kf.q, z, np.maximum(std, MIN_STD) ** 2)


@dataclass
class Estimate:
    """The fused state of the vehicle at platform time ``t`` [s]."""

    t: float
    p: float
    v: float
    a: float
    gap: float
    gap_rate: float


class Fusion:
    """Fuses odometry, IMU and range sensor readings into an :class:`Estimate`."""

    def __init__(
        self,
        speed_std: float,
        accel_std: float,
        gap_std: float,
        jerk_density: float = 1.0,
        p_std: float = 1e-3,
    ) -> None:
        self.std = np.array([p_std, speed_std, accel_std])
        self.gap_std = gap_std
        self.kf = KalmanFilter(3, jerk_density, np.zeros(3), np.eye(3))
        self.gap_kf = KalmanFilter(2, 1.0, np.zeros(2), np.eye(2))
        self._H = np.eye(3)
        self._Hg = np.array([[1.0, 0.0]])
        self._gap_std = np.array([gap_std])
        self.t = 0.0
        warm_up()

    def step(self, t: float, p: float, v: float, a: float, gap: float) -> Estimate:
        """One fusion tick at platform time ``t`` with odometry ``p, v``, IMU ``a``, ``gap``."""
        dt = t - self.t
        self.t = t
        _step(self.kf, dt, np.array([p, v, a]), self.std, self._H)
        if math.isfinite(gap):
            _step(self.gap_kf, dt, np.array([gap]), self._gap_std, self._Hg)
            g, gr = float(self.gap_kf.x[0]), float(self.gap_kf.x[1])
        else:
            self.gap_kf.initialised = False
            g, gr = math.nan, math.nan
        x = self.kf.x
        return Estimate(t, float(x[0]), float(x[1]), float(x[2]), g, gr)
