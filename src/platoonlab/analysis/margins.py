"""Exact internal stability of one vehicle's delayed loop, in closed form and vectorised.

The loop of follower i (eq. ``transfer_function_H``'s denominator)::

    tau s^3 + s^2 + r e^{-Δs} (ka s^2 + c s + kp) = 0,      c = kv + kp h

is a retarded quasi-polynomial ``P(s) + e^{-Δs} Q(s)``. Its roots reach the imaginary
axis only at the ω > 0 where ``|P(jω)| = |Q(jω)|``, a cubic in x = ω² (|e^{-jωΔ}| = 1)::

    F(x) = tau^2 x^3 + (1 - r^2 ka^2) x^2 + r^2 (2 ka kp - c^2) x - r^2 kp^2 = 0,

at the delays ``Δ_k = (θ + 2πk)/ω`` with ``e^{-jθ} = -P(jω)/Q(jω)``; a pair crosses to the
right half-plane as Δ grows when ``F'(x) > 0`` and back when ``F'(x) < 0`` (Cooke and van
den Driessche, "On zeroes of some transcendental equations", Funkcialaj Ekvacioj 29, 1986).
With the number of right-half-plane roots at Δ = 0 (the cubic
``tau s^3 + (1 + r ka) s^2 + r c s + r kp``) this gives the exact count at any Δ, so the
verdict at the configured delay (stability switches included) and the exact delay margin:
the largest Δ* such that the loop is stable for every Δ in [0, Δ*) (0 when unstable at
Δ = 0, inf when never destabilised).

With ``delay_own_state = False`` the loop's own terms are undelayed and the scalar loop is
the delay-free cubic: stable for every Δ or for none.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.peaks import FloatArray

ArrayLike = npt.ArrayLike
BoolArray = npt.NDArray[np.bool_]
IntArray = npt.NDArray[np.int64]

_ROOT_TOL = 1e-9  # relative tolerance for "real" and "positive" roots [-]


@dataclass(frozen=True)
class LoopStability:
    """Exact verdicts for a batch of scalar loops (arrays of the parameters' shape ``S``).

    ``crossing_omega``, ``crossing_delay`` and ``crossing_direction`` have shape ``S + (3,)``
    (one column per root of F, NaN / 0 where there is none): the crossing frequency [rad/s],
    the smallest crossing delay Δ_0 [s] (the others are Δ_0 + 2πk/ω) and +1 for a crossing
    to the right, -1 back to the left.
    """

    stable: BoolArray  # asymptotically stable at the configured Δ
    delay_margin: FloatArray  # [s]
    rhp_at_zero: IntArray  # right-half-plane roots at Δ = 0
    rhp: IntArray  # right-half-plane roots at the configured Δ
    crossing_omega: FloatArray
    crossing_delay: FloatArray
    crossing_direction: IntArray


def _cubic_roots(
    c3: FloatArray, c2: FloatArray, c1: FloatArray, c0: FloatArray
) -> npt.NDArray[np.complex128]:
    """Roots of ``c3 x^3 + c2 x^2 + c1 x + c0`` for every element (``c3 != 0``), shape S+(3,)."""
    shape = c3.shape
    comp = np.zeros((*shape, 3, 3))
    comp[..., 0, 0] = -c2 / c3
    comp[..., 0, 1] = -c1 / c3
    comp[..., 0, 2] = -c0 / c3
    comp[..., 1, 0] = 1.0
    comp[..., 2, 1] = 1.0
    roots: npt.NDArray[np.complex128] = np.linalg.eigvals(comp).astype(np.complex128)
    return roots


def rhp_roots_delay_free(
    tau: ArrayLike, kp: ArrayLike, kv: ArrayLike, ka: ArrayLike, h: ArrayLike, r: ArrayLike
) -> IntArray:
    """Right-half-plane roots of ``tau s^3 + (1 + r ka) s^2 + r (kv + kp h) s + r kp``."""
    tau_, kp_, kv_, ka_, h_, r_ = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (tau, kp, kv, ka, h, r))
    )
    roots = _cubic_roots(tau_, 1.0 + r_ * ka_, r_ * (kv_ + kp_ * h_), r_ * kp_)
    scale = np.maximum(1.0, np.abs(roots).max(axis=-1, keepdims=True))
    count: IntArray = np.sum(roots.real > _ROOT_TOL * scale, axis=-1).astype(np.int64)
    return count


def loop_stability(
    *,
    tau: ArrayLike,
    kp: ArrayLike,
    kv: ArrayLike,
    ka: ArrayLike,
    h: ArrayLike,
    delay: ArrayLike,
    r: ArrayLike,
    delay_own_state: bool = True,
) -> LoopStability:
    """Exact stability of ``tau s^3 + s^2 + r e^{-Δs}(ka s^2 + (kv + kp h) s + kp)``.

    All arguments broadcast; tau, h, Δ in s, gains in SI (1/s^2, 1/s, -).
    """
    tau_, kp_, kv_, ka_, h_, dl, r_ = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (tau, kp, kv, ka, h, delay, r))
    )
    shape = tau_.shape
    c = kv_ + kp_ * h_
    n0 = rhp_roots_delay_free(tau_, kp_, kv_, ka_, h_, r_)
    if not delay_own_state:
        stable0 = n0 == 0
        return LoopStability(
            stable=stable0,
            delay_margin=np.where(stable0, np.inf, 0.0),
            rhp_at_zero=n0,
            rhp=n0,
            crossing_omega=np.full((*shape, 3), np.nan),
            crossing_delay=np.full((*shape, 3), np.nan),
            crossing_direction=np.zeros((*shape, 3), dtype=np.int64),
        )
    # F(x) = |P(jω)|^2 - |Q(jω)|^2 with x = ω^2 (Q includes the factor r).
    f3 = tau_**2
    f2 = 1.0 - r_**2 * ka_**2
    f1 = r_**2 * (2.0 * ka_ * kp_ - c**2)
    f0 = -(r_**2) * kp_**2
    xr = _cubic_roots(f3, f2, f1, f0)
    scale = np.maximum(1.0, np.abs(xr))
    real_pos = (np.abs(xr.imag) <= 1e-7 * scale) & (xr.real > _ROOT_TOL * scale)
    x = np.where(real_pos, xr.real, 1.0)
    for _ in range(3):  # Newton polish of the eigenvalue roots
        fx = ((f3[..., None] * x + f2[..., None]) * x + f1[..., None]) * x + f0[..., None]
        dfx = (3 * f3[..., None] * x + 2 * f2[..., None]) * x + f1[..., None]
        x = np.where(real_pos & (dfx != 0), x - fx / np.where(dfx == 0, 1.0, dfx), x)
    dfdx = (3 * f3[..., None] * x + 2 * f2[..., None]) * x + f1[..., None]
    w = np.sqrt(x)
    s = 1j * w
    p_s = tau_[..., None] * s**3 + s**2
    q_s = r_[..., None] * (ka_[..., None] * s**2 + c[..., None] * s + kp_[..., None])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        z = -p_s / q_s  # = e^{-jωΔ} at a crossing (placeholders where there is none)
    theta = np.mod(-np.angle(z), 2 * np.pi)
    d0 = theta / w
    direction = np.where(real_pos, np.sign(dfdx), 0).astype(np.int64)
    omega_c = np.where(real_pos, w, np.nan)
    delay_c = np.where(real_pos, d0, np.nan)
    # Crossings passed at the configured Δ: k >= 0 with Δ_0 + 2πk/ω < Δ.
    period = 2 * np.pi / w
    passed = np.where(real_pos & (dl[..., None] > d0), np.ceil((dl[..., None] - d0) / period), 0.0)
    rhp = n0 + 2 * np.sum(direction * passed.astype(np.int64), axis=-1)
    first = np.min(np.where(real_pos, d0, np.inf), axis=-1)
    margin = np.where(n0 == 0, first, 0.0)
    return LoopStability(
        stable=rhp <= 0,
        delay_margin=margin,
        rhp_at_zero=n0,
        rhp=np.maximum(rhp, 0),
        crossing_omega=omega_c,
        crossing_delay=delay_c,
        crossing_direction=direction,
    )
