"""The closed-form string-stability functions H_l(jω) with the exact delay (no Padé).

eq. ``transfer_function_H`` (homogeneous MPF, Abolfazli et al. 2021)::

    H_l(s) = e^{-Δs} (ka s^2 + (kv - kp h (r - l)) s + kp)
             / (tau s^3 + s^2 + r e^{-Δs} (ka s^2 + (kv + kp h) s + kp))

so that ``P_i = Σ_{l=1..r} H_l P_{i-l}`` (positions, Laplace domain). With
``delay_own_state = False`` the vehicle's own states are used undelayed and the
``e^{-Δs}`` of the denominator is dropped. Every argument broadcasts (numpy rules), so one
call evaluates many gain sets, headways and delays at many frequencies; the string
specification (eq. ``string_stability_specification``) is ``||H_l||∞ <= 1/r``.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.peaks import FloatArray, Peak, hinf

ArrayLike = npt.ArrayLike
ComplexArray = npt.NDArray[np.complex128]


def h_l(
    omega: ArrayLike,
    *,
    tau: ArrayLike,
    kp: ArrayLike,
    kv: ArrayLike,
    ka: ArrayLike,
    h: ArrayLike,
    delay: ArrayLike,
    r: ArrayLike,
    l: ArrayLike,  # noqa: E741 - the paper's index l
    delay_own_state: bool = True,
) -> ComplexArray:
    """``H_l(jω)`` (eq. ``transfer_function_H``); ω in rad/s, tau, h, Δ in s."""
    s = 1j * np.asarray(omega, dtype=np.float64)
    tau_, kp_, kv_, ka_ = (np.asarray(x, dtype=np.float64) for x in (tau, kp, kv, ka))
    h_, dl, r_, l_ = (np.asarray(x, dtype=np.float64) for x in (h, delay, r, l))
    e = np.exp(-s * dl)
    num = e * (ka_ * s**2 + (kv_ - kp_ * h_ * (r_ - l_)) * s + kp_)
    own = e if delay_own_state else 1.0
    den = tau_ * s**3 + s**2 + r_ * own * (ka_ * s**2 + (kv_ + kp_ * h_) * s + kp_)
    out: ComplexArray = num / den
    return out


def hinf_h_l(
    *,
    tau: ArrayLike,
    kp: ArrayLike,
    kv: ArrayLike,
    ka: ArrayLike,
    h: ArrayLike,
    delay: ArrayLike,
    r: ArrayLike,
    l: ArrayLike,  # noqa: E741
    delay_own_state: bool = True,
    grid: FloatArray | None = None,
) -> Peak:
    """``||H_l||∞`` and its peak frequency for every broadcast parameter set.

    Returns a :class:`~platoonlab.analysis.peaks.Peak` whose arrays have the broadcast shape
    of the parameters. ``|H_l(0)| = 1/r`` is a candidate (the sup may be the ω -> 0 limit,
    reported as ``omega = 0``). The norm is finite only for an internally stable loop; check
    that separately (:mod:`platoonlab.analysis.margins`).
    """
    params = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (tau, kp, kv, ka, h, delay, r, l))
    )
    shape = params[0].shape
    tau_, kp_, kv_, ka_, h_, dl, r_, l_ = (p[..., None] for p in params)

    def magnitude(w: FloatArray) -> FloatArray:
        val = h_l(
            w,
            tau=tau_,
            kp=kp_,
            kv=kv_,
            ka=ka_,
            h=h_,
            delay=dl,
            r=r_,
            l=l_,
            delay_own_state=delay_own_state,
        )
        return np.abs(val)

    return hinf(magnitude, shape, grid=grid, at_zero=1.0 / params[6])
