"""Actuation limits and the stopped state of one vehicle, around the exact lag step.

The low-level loop turns a commanded acceleration into the one the plant receives:

* jerk limit: the output moves by at most ``du_max`` [m/s^2] per low-level tick
  (``lowlevel.jerk_limit`` [m/s^3] times the tick period);
* acceleration limits: the output is clipped to ``vehicle.accel_limits = [lo, hi]``
  [m/s^2]; since ``tau a' + a = u`` is a first-order lag, ``a`` then stays within them too;
* a non-finite command (NaN, ±inf: a failed law, a corrupted input) is never passed on: the
  output brakes as hard as the jerk limit allows (``u_prev - du_max``), clipped to the
  limits; when that is not finite either (no jerk limit, or a non-finite ``u_prev``) it is
  ``lo``, and 0 when no finite lower limit exists. The output is finite whenever one of
  those is; for finite inputs the result is the same, bit for bit, as without this rule.

The plant step (:func:`advance`) adds two state constraints:

* ``vehicle.max_speed``: at or above it a positive command is replaced by 0 (a speed
  governor) and the speed is clipped to it;
* no reverse (``vehicle.allow_reverse = false``): a vehicle whose speed would go below 0
  stops (``v = a = 0``) and stays at rest, ignoring commands ``u <= 0``, until it is
  commanded forward.
"""

from __future__ import annotations

import math
from typing import Any

from platoonlab.jit import njit
from platoonlab.model.lag import lag_step


@njit(cache=True, inline="always")
def limit_command(u: float, u_prev: float, lo: float, hi: float, du_max: float) -> float:
    """The low-level output for command ``u`` given the previous output ``u_prev`` [m/s^2]."""
    if not math.isfinite(u):
        return brake_command(u_prev, lo, hi, du_max)
    out = u
    if out > u_prev + du_max:
        out = u_prev + du_max
    elif out < u_prev - du_max:
        out = u_prev - du_max
    if out > hi:
        out = hi
    elif out < lo:
        out = lo
    return out


@njit(cache=True, inline="always")
def brake_command(u_prev: float, lo: float, hi: float, du_max: float) -> float:
    """The output that replaces a non-finite command: the hardest braking the jerk limit
    allows from ``u_prev``, within ``[lo, hi]``; ``lo`` or 0 when that is not finite."""
    out = u_prev - du_max
    if not math.isfinite(out):
        out = lo if math.isfinite(lo) else 0.0
    return max(min(out, hi), lo)


@njit(cache=True)
def advance(
    p: float,
    v: float,
    a: float,
    u: float,
    c: Any,
    vmax: float,
    allow_reverse: bool,
    stopped: bool,
) -> tuple[float, float, float, float, bool]:
    """One exact ZOH step (coefficients ``c`` from :func:`~platoonlab.model.lag.coefficient_vector`)
    under the speed limit and the no-reverse rule.

    Returns ``(p, v, a, u_applied, stopped)``: the new state, the command the plant actually
    received over the step [m/s^2] and whether the vehicle is now at rest.
    """
    return advance_c(
        p, v, a, u, c[0], c[1], c[2], c[3], c[4], c[5], c[6], vmax, allow_reverse, stopped
    )


@njit(cache=True, inline="always")
def advance_c(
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
    vmax: float,
    allow_reverse: bool,
    stopped: bool,
) -> tuple[float, float, float, float, bool]:
    """:func:`advance` with the seven coefficients as scalars (the engine's hot path)."""
    if v >= vmax and u > 0.0:
        u = 0.0
    if stopped and not allow_reverse and u <= 0.0:
        return p, 0.0, 0.0, u, True
    p_new, v_new, a_new = lag_step(p, v, a, u, a_a, a_u, v_a, v_u, p_v, p_a, p_u)
    if v_new > vmax:
        v_new = vmax
        a_new = min(a_new, 0.0)
    if not allow_reverse and v_new < 0.0:
        # Stops within the step: it never moves backwards.
        return max(p_new, p), 0.0, 0.0, u, True
    return p_new, v_new, a_new, u, False
