r"""The safety supervisor: a stage between any law and the low level that keeps a safe gap.

Every engine calls :func:`supervise` on the command of the law (or of the fallback) of
follower ``i`` at its controller tick, before the low-level loop: the native kernel, the
shared pipeline SUMO runs, and the runtime's :class:`platoonlab.runtime.supervisor.Supervisor`.
The filter is the closed form of ``min |u - u_nom|  s.t.  -b_p <= u <= u_max(x)``
(one constraint from above, Ames et al. 2019, "Control Barrier Functions: Theory and
Applications", ECC, sec. III; the floor is the predecessor assumption below made true
inside the platoon)::

    u = min(max(u_nom, -b_p), u_max),   u_max = clip(-b + rate * h(x), -b, A)

and ``u_nom`` not finite gives ``u = -b``. It acts (``u != u_nom``) only when the ceiling
is below the law's command, i.e. when the barrier ``h`` is within ``(A + b) / rate`` of 0.

The barrier (a braking-distance rule in the style of RSS, Shalev-Shwartz, Shammah and
Shashua 2017, "On a Formal Model of Safe and Scalable Self-driving Cars", arXiv:1708.06374,
def. 1, adapted to the powertrain lag). Symbols, for follower ``i`` at a controller tick:
``g`` the radar gap, ``c = v_p - v`` the radar closing rate (positive: opening), ``v, a`` the
own speed and acceleration, ``v_p = max(v + c, 0)``, ``tau`` the own lag, ``b`` the own
guaranteed deceleration (``safety.decel``), ``b_p >= b`` the predecessor's worst case
(``safety.pred_decel``), ``A >= 0`` the acceleration ceiling (``safety.accel``),
``d`` = ``safety.standstill``, ``theta`` the reaction time (below)::

    Z   = max(v + tau a, 0)
    D_i = tau v + Z theta + A theta^2 / 2 + (Z + A theta)^2 / (2 b)     own travel, at most
    D_p = v_p^2 / (2 b_p) + B                                           predecessor's, at least
    h   = min(g - d - D_i + D_p,  g + tau c - d)

``B = 0``, or, when the vehicle holds a broadcast acceleration ``a_b`` of its predecessor
sampled ``age`` ago and ``tau_p <= tau``: ``B = k tau_p (S - tau_p (1 - exp(-S/tau_p)))`` with
``k = max(a_b + b_p, 0) exp(-age/tau_p)`` and ``S = v_p / b_p`` (the predecessor's own lag
delays its braking too: the broadcast acceleration makes the bound less conservative).

Assumptions. (A1) Plants ``tau a' + a = u`` (eq. ``vehicel_model``) with no reverse (a vehicle
that reaches v = 0 stops with a = 0 and holds while u <= 0); a top speed only lowers travel.
(A2) The predecessor's applied command is never below ``-b_p`` and its acceleration started
at or above it (the leader's profile must respect it; followers are floored at ``-b_p`` by
this filter and start at a = 0), so ``a_p >= -b_p`` and ``a_p(s) >= -b_p + k exp(-s/tau_p)``.
(A3) The own vehicle can brake at ``b``: its low level reaches a command ``<= -b`` within
``theta - T_c`` of a tick that asks for it (``vehicle.accel_limits[0] <= -b``, checked).
(A4) Measurements at the tick are exact (gap, closing rate, own v and a, the broadcast a):
sensor error must be covered by ``d``. (A5) ``h >= 0`` at the first tick.

Reaction time. A tick decides the command for ``[t_k, t_k + T_c)``; the next tick may ask
for ``-b``, which the low level (ticks every ``T_l``, a change of at most ``du`` per tick)
applies after at most ``n = ceil((A + b) / du)`` ticks (``n = 1`` without a jerk limit), so
``theta = T_c + n T_l + safety.reaction`` bounds the time from a tick until the applied
command is ``<= -b``; before that it is ``<= A`` (the ceiling never exceeds ``A`` and the
low level only moves towards the command).

Proof that the gap stays ``>= d``. Let tick ``k`` have ``h >= 0``. Whatever it commands, the
applied ``u_i(s) <= A`` for ``s < theta`` and, if a later tick finds ``h < 0`` (it then
commands ``-b``, and keeps doing so while ``h < 0``), ``u_i(s) <= -b`` after that; a later tick
with ``h >= 0`` restarts the argument. Write ``z = v + tau a``: between stops ``z' = u``
exactly, and ``int_0^s v = int_0^s z + tau (v(0) - v(s))`` (also across stops, where v = 0
and z resets to 0). Hence ``z_i(s) <= zeta(s) = Z + A min(s, theta) - b (s - theta)^+``
(a reset to 0 stays below ``zeta``, which is >= 0 before theta, and after theta a stopped
vehicle stays stopped), and the own travel ``F(s) <= tau (v - v_i(s)) + int_0^s zeta^+``.
By (A2) the predecessor's speed ``v_p(s) >= w(s) = v_p - b_p s (+ k tau_p (1 - e^{-s/tau_p}))``
and its travel ``P(s) >= int_0^s w^+``. The gap ``g(s) = g + P(s) - F(s)`` has its minimum at
``s = 0``, at the end, or where it stops falling, ``v_i(s) = v_p(s)``; there
``v_i(s) >= w(s)^+``, so ``g(s) >= G(s) = g + int_0^s (w^+ - zeta^+) - tau v + tau w(s)^+``.
``G`` is concave while ``w > 0`` (``G'' = w' - zeta' + tau w''``: ``-b_p - A - ...`` before
theta and ``b - b_p + k e^{-s/tau_p}(1 - tau/tau_p) <= 0`` after, by ``b <= b_p`` and
``tau_p <= tau``; the kink of ``zeta^+`` at 0 only lowers ``G'``) and decreasing after
(``G' = -zeta^+``), so ``min G = min(G(0+), G(inf))`` with ``G(0+) = g + tau c`` and
``G(inf) = g + int w^+ - int zeta^+ - tau v >= g + D_p - D_i``. Both are ``>= d`` when
``h >= 0``, and ``g >= d`` too. In the simulator the plant is the exact ZOH of (A1) and
commands are held over whole steps, so the bound holds at every sample up to rounding:
the tests check ``min gap >= d - 1e-9 m``.

The stage is pure and compiled (``inline="always"``): the kernels paste it in, and the
runtime calls :func:`supervise` from Python.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.config.safety import DEFAULT_DECEL
from platoonlab.errors import ConfigError
from platoonlab.jit import njit

F = npt.NDArray[np.float64]

COLUMNS = ("decel", "pred_decel", "accel", "theta", "standstill", "rate", "tau", "tau_pred")
"""Columns of a vehicle's safety row (:func:`vehicle_rows`): b, b_p, A [m/s^2], theta [s],
d [m], rate [1/s^2], tau and its predecessor's tau [s]."""
DECEL, PRED_DECEL, ACCEL, THETA, STANDSTILL, RATE, TAU, TAU_PRED = range(len(COLUMNS))


def decel(config: Config) -> float:
    """``b`` [m/s^2]: ``safety.decel``, by default the weakest braking limit among the
    followers, ``min_i -vehicle.accel_limits[0]`` (:data:`DEFAULT_DECEL` without limits), so
    (A3) holds for every follower as configured."""
    if config.safety.decel is not None:
        return config.safety.decel
    limits = [-v.accel_limits[0] for v in config.vehicles[1:] if v.accel_limits is not None]
    return min(limits, default=DEFAULT_DECEL)


def pred_decel(config: Config) -> float:
    """``b_p`` [m/s^2]: ``safety.pred_decel``, by default ``b`` (:func:`decel`); raises
    :class:`ConfigError` when it is below ``b``."""
    b = decel(config)
    b_p = b if config.safety.pred_decel is None else config.safety.pred_decel
    if b > b_p:
        raise ConfigError(
            f"safety.decel: must be <= pred_decel ({b_p}): the guarantee needs the vehicle to"
            f" brake no harder than its predecessor may, got {b} (the followers' braking limit"
            " when not given)"
        )
    return b_p


def reaction_time(
    config: Config, ctrl_period: float, ll_period: float, du_max: float, dt: float, accel: float
) -> float:
    """``theta = T_c + n T_l + safety.reaction`` [s] (module docstring): ``T_c`` and ``T_l``
    the controller and low-level periods (``dt`` when they run every step), ``du_max`` the
    jerk limit's change per low-level tick [m/s^2] (inf: none)."""
    t_c = ctrl_period if ctrl_period > 0.0 else dt
    t_l = ll_period if ll_period > 0.0 else dt
    span = accel + decel(config)
    ticks = 1 if not math.isfinite(du_max) else max(1, math.ceil(span / du_max - 1e-12))
    return t_c + ticks * t_l + config.safety.reaction


def vehicle_rows(
    config: Config, ctrl_period: float, ll_period: float, du_max: float, dt: float
) -> F:
    """The (N, len(COLUMNS)) safety rows of ``config``'s vehicles (the leader's row is never
    read). Raises :class:`ConfigError` when a vehicle cannot brake at ``safety.decel``."""
    sf = config.safety
    b, b_p = decel(config), pred_decel(config)
    n = config.n
    rows = np.zeros((n, len(COLUMNS)))
    for i, veh in enumerate(config.vehicles):
        lo, hi = veh.accel_limits or (-math.inf, math.inf)
        if i > 0 and lo > -b:
            raise ConfigError(
                f"safety.decel: vehicle {i} cannot brake at {b} m/s^2, its"
                f" vehicle.accel_limits[0] is {lo}: lower decel or widen the limit"
            )
        accel = min(sf.accel, hi)
        rows[i, DECEL] = b
        rows[i, PRED_DECEL] = b_p
        rows[i, ACCEL] = accel
        rows[i, THETA] = reaction_time(config, ctrl_period, ll_period, du_max, dt, accel)
        rows[i, STANDSTILL] = sf.standstill
        rows[i, RATE] = sf.rate
        rows[i, TAU] = veh.tau
        rows[i, TAU_PRED] = config.vehicles[i - 1].tau if i > 0 else veh.tau
    return rows


def predecessor_links(config: Config) -> npt.NDArray[np.int64]:
    """Per vehicle, the index (in ``config.topology.links()`` receiver order, as the kernel
    sorts them) of the link from its predecessor, -1 when it does not hear it."""
    topo = config.topology
    links = [(j, i) for i in range(topo.vehicles) for j in topo.neighbors[i]]
    out = np.full(config.n, -1, dtype=np.int64)
    for lk, (j, i) in enumerate(links):
        if j == i - 1:
            out[i] = lk
    return out


@njit(cache=True, inline="always")
def barrier(
    i: int, sf: Any, gap: float, gap_rate: float, v: float, a: float, a_pred: float, age: float
) -> float:
    """``h`` [m] of follower ``i`` (module docstring) from the radar ``gap`` [m] and closing
    rate ``gap_rate = v_p - v`` [m/s], the own ``v, a`` and the predecessor's broadcast
    acceleration ``a_pred`` sampled ``age`` [s] ago (NaN / inf when none)."""
    b = float(sf[i, DECEL])
    b_p = float(sf[i, PRED_DECEL])
    acc = float(sf[i, ACCEL])
    theta = sf[i, THETA]
    tau = sf[i, TAU]
    tau_p = sf[i, TAU_PRED]
    d = sf[i, STANDSTILL]
    v_p = max(v + gap_rate, 0.0)
    z = max(v + tau * a, 0.0)
    z_end = z + acc * theta
    d_own = tau * max(v, 0.0) + z * theta + 0.5 * acc * theta * theta + z_end * z_end / (2.0 * b)
    d_pred = v_p * v_p / (2.0 * b_p)
    if tau_p <= tau and math.isfinite(a_pred) and math.isfinite(age):
        k = (a_pred + b_p) * math.exp(-max(age, 0.0) / tau_p)
        if k > 0.0:
            s = v_p / b_p
            d_pred += k * tau_p * (s - tau_p * (1.0 - math.exp(-s / tau_p)))
    return float(min(gap - d - d_own + d_pred, gap + tau * gap_rate - d))


@njit(cache=True, inline="always")
def supervise(
    u_nom: float,
    i: int,
    sf: Any,
    gap: float,
    gap_rate: float,
    v: float,
    a: float,
    a_pred: float,
    age: float,
) -> float:
    """The command of follower ``i`` after the supervisor (module docstring) [m/s^2]."""
    b = float(sf[i, DECEL])
    if not math.isfinite(u_nom):
        return -b
    h = barrier(i, sf, gap, gap_rate, v, a, a_pred, age)
    ceiling = -b + float(sf[i, RATE]) * h if h > 0.0 else -b
    ceiling = min(ceiling, float(sf[i, ACCEL]))
    u = max(u_nom, -float(sf[i, PRED_DECEL]))
    return min(u, ceiling)
