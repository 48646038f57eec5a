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

from platoonlab.analysis.peaks import OMEGA_MAX, FloatArray, Peak, hinf, log_grid

ArrayLike = npt.ArrayLike
CHUNK = 256  # parameter sets per vectorised H∞ pass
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


def magnitude_h_l(
    omega: FloatArray,
    *,
    tau: FloatArray,
    kp: FloatArray,
    kv: FloatArray,
    ka: FloatArray,
    h: FloatArray,
    delay: FloatArray,
    r: FloatArray,
    l: FloatArray,  # noqa: E741
    delay_own_state: bool = True,
) -> FloatArray:
    """``|H_l(jω)|`` in real arithmetic (the hot loop of the H∞ search and of the maps).

    With ``s = jω``: ``|e^{-jωΔ}| = 1``, ``s^2 = -ω^2``, ``s^3 = -jω^3`` and
    ``e^{-jωΔ} = cos ωΔ - j sin ωΔ``; the same value as ``abs(h_l(...))``.
    """
    w2 = omega * omega
    num = np.hypot(kp - ka * w2, (kv - kp * h * (r - l)) * omega)
    q_re = kp - ka * w2
    q_im = (kv + kp * h) * omega
    if delay_own_state:
        cos = np.cos(omega * delay)
        sin = np.sin(omega * delay)
        d_re = -w2 + r * (cos * q_re + sin * q_im)
        d_im = -tau * w2 * omega + r * (cos * q_im - sin * q_re)
    else:
        d_re = -w2 + r * q_re
        d_im = -tau * w2 * omega + r * q_im
    with np.errstate(divide="ignore", invalid="ignore"):
        out: FloatArray = num / np.hypot(d_re, d_im)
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
    of the parameters. The default grid runs from 1e-4 rad/s to the larger of 1e3 rad/s and
    ten times ``(1 + r ka)/tau``, beyond which |H_l| decays like ``ka/(tau ω)``.
    ``|H_l(0)| = 1/r`` is a candidate (the sup may be the ω -> 0 limit, reported as
    ``omega = 0``). The norm is finite only for an internally stable loop; check
    that separately (:mod:`platoonlab.analysis.margins`).
    """
    params = np.broadcast_arrays(
        *(np.asarray(x, dtype=np.float64) for x in (tau, kp, kv, ka, h, delay, r, l))
    )
    shape = params[0].shape
    if grid is None and params[0].size:
        # Above ω ~ (1 + r ka)/tau, |H_l| ~ ka/(tau ω) only decays: the grid must reach it.
        top = float(np.max((1.0 + params[6] * params[3]) / params[0]))
        grid = log_grid(hi=max(OMEGA_MAX, 10.0 * top))
    flat = [p.reshape(-1) for p in params]
    size = flat[0].size
    norm = np.empty(size)
    omega = np.empty(size)
    for lo in range(0, size, CHUNK):  # chunks keep the (set x ω) arrays in cache
        part = [p[lo : lo + CHUNK] for p in flat]
        tau_, kp_, kv_, ka_, h_, dl, r_, l_ = (p[:, None] for p in part)

        def magnitude(
            w: FloatArray,
            tau_: FloatArray = tau_,
            kp_: FloatArray = kp_,
            kv_: FloatArray = kv_,
            ka_: FloatArray = ka_,
            h_: FloatArray = h_,
            dl: FloatArray = dl,
            r_: FloatArray = r_,
            l_: FloatArray = l_,
        ) -> FloatArray:
            return magnitude_h_l(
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

        peak = hinf(magnitude, (part[0].size,), grid=grid, at_zero=1.0 / part[6])
        norm[lo : lo + CHUNK] = peak.norm
        omega[lo : lo + CHUNK] = peak.omega
    return Peak(norm=norm.reshape(shape), omega=omega.reshape(shape))
