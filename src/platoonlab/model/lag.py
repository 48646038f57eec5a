"""Third-order vehicle with powertrain lag (eq. ``vehicel_model``), exact under zero-order hold.

``p' = v``, ``v' = a``, ``tau a' + a = u``. With ``u`` held constant over a step ``dt`` and
``e = exp(-dt / tau)`` the exact solution is::

    a(t+dt) = e a + (1 - e) u
    v(t+dt) = v + tau (1 - e) a + (dt - tau (1 - e)) u
    p(t+dt) = p + dt v + (tau dt - tau^2 (1 - e)) a + (dt^2 / 2 - tau dt + tau^2 (1 - e)) u

(the double integrals of the lag's impulse response ``exp(-t/tau)/tau``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from platoonlab.jit import njit


class LagCoefficients(NamedTuple):
    """Per-vehicle coefficients of the exact ZOH step (arrays of the vehicles' shape)."""

    a_a: npt.NDArray[np.float64]
    a_u: npt.NDArray[np.float64]
    v_a: npt.NDArray[np.float64]
    v_u: npt.NDArray[np.float64]
    p_v: npt.NDArray[np.float64]
    p_a: npt.NDArray[np.float64]
    p_u: npt.NDArray[np.float64]


def zoh_coefficients(tau: npt.ArrayLike, dt: float) -> LagCoefficients:
    """Exact ZOH coefficients for lags ``tau`` [s] and step ``dt`` [s]."""
    t = np.asarray(tau, dtype=np.float64)
    if np.any(t <= 0) or dt <= 0:
        raise ValueError("tau and dt must be > 0")
    # 1 - e computed without cancellation for dt << tau.
    one_minus_e = -np.expm1(-dt / t)
    e = 1.0 - one_minus_e
    tail = t * dt - t * t * one_minus_e  # ∫0^dt tau (1 - exp(-s/tau)) ds
    return LagCoefficients(
        a_a=e,
        a_u=one_minus_e,
        v_a=t * one_minus_e,
        v_u=dt - t * one_minus_e,
        p_v=np.full_like(t, dt),
        p_a=tail,
        p_u=0.5 * dt * dt - tail,
    )


def zoh_scalar(tau: float, dt: float) -> tuple[float, float, float, float, float, float, float]:
    """:func:`zoh_coefficients` of one vehicle, in Python floats (``a_a, a_u, v_a, v_u, p_v,
    p_a, p_u``, the arguments of :func:`lag_step` after the state): the same formulas
    without numpy's per-call cost, for a vehicle process stepping its plant at 50 Hz."""
    if not tau > 0 or not dt > 0:
        raise ValueError("tau and dt must be > 0")
    one_minus_e = -math.expm1(-dt / tau)
    tail = tau * dt - tau * tau * one_minus_e
    return (
        1.0 - one_minus_e,
        one_minus_e,
        tau * one_minus_e,
        dt - tau * one_minus_e,
        dt,
        tail,
        0.5 * dt * dt - tail,
    )


@njit(cache=True, inline="always")
def lag_step(
    p: float,
    v: float,
    a: float,
    u: float,
    a_a: float,
    a_u: float,
    v_a: float,
    v_u: float,
    p_v: float,
    p_a: float,
    p_u: float,
) -> tuple[float, float, float]:
    """One exact step of one vehicle; returns the new ``(p, v, a)``."""
    return (
        p + p_v * v + p_a * a + p_u * u,
        v + v_a * a + v_u * u,
        a_a * a + a_u * u,
    )


def coefficient_vector(tau: npt.ArrayLike, s: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The seven ZOH coefficients for lags ``tau`` [s] over spans ``s >= 0`` [s], stacked
    on a last axis in the order of :class:`LagCoefficients`; ``s = 0`` gives the identity.

    Advancing a stored sample by a fraction of a step with these is how a state delayed by
    any Δ (not only a multiple of dt) is obtained exactly from the sampled history.
    """
    t, span = np.broadcast_arrays(np.asarray(tau, dtype=np.float64), np.asarray(s, np.float64))
    if np.any(t <= 0) or np.any(span < 0):
        raise ValueError("tau must be > 0 and s >= 0")
    one_minus_e = -np.expm1(-span / t)
    tail = t * span - t * t * one_minus_e
    return np.stack(
        [
            1.0 - one_minus_e,
            one_minus_e,
            t * one_minus_e,
            span - t * one_minus_e,
            span.copy(),
            tail,
            0.5 * span * span - tail,
        ],
        axis=-1,
    )
