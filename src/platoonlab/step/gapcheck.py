r"""The redundant gap and its consistency check: a stage before every law, in every engine.

Follower ``i`` has two measurements of its gap to the predecessor at a controller tick
(period ``T_c``):

- source A, the range sensor: ``A = g + b_g + sigma_g n`` (``[sensors] gap_bias``,
  ``gap_noise``), NaN when there is no reading;
- source B, V2V and odometry: the predecessor's held broadcast ``(p_b, v_b, a_b)`` sampled
  ``age`` ago, extrapolated, minus the own odometry position and the predecessor's length::

      B = p_b + v_b age + a_b age^2 / 2 - p_i - L_{i-1}

  NaN when the vehicle does not hear its predecessor or ``age > gap_check.max_age``. Its
  error has std ``sigma_B = sqrt((sigma_v age)^2 + (sigma_a age^2 / 2)^2)`` (odometry and
  IMU noise of the broadcast) and mean ``b_v age`` (the speed bias).

With the gap rate ``c`` of the Doppler channel (fault-free, :mod:`platoonlab.sensors`) the
stage runs three tests (Basseville and Nikiforov 1993, "Detection of Abrupt Changes",
sec. 2.2, the CUSUM of Page 1954; Siegmund's approximation for its run lengths, ibid.
eq. 5.2.44):

1. per source, the radar's innovation ``e = A_k - A_{k-1} - (c_k + c_{k-1}) T_c / 2`` with
   ``sigma_e^2 = 2 sigma_g^2 + sigma_0^2``: *dropout* when ``A`` is NaN; *stuck* when
   ``stuck_ticks`` readings in a row are identical while ``sigma_g > 0`` or ``c != 0`` (a
   noisy or moving reading never repeats to the bit); *innovation* when the variance CUSUM
   ``V = max(0, V + e^2/sigma_e^2 - k_v)`` exceeds ``H_v`` (a noise burst, or a jump);
2. the residual ``r = A - B - (b_g - b_v age)`` with ``sigma_r^2 = sigma_g^2 + sigma_B^2 +
   sigma_0^2``: two-sided CUSUM ``S+ = max(0, S+ + z - kappa)``, ``S- = max(0, S- - z -
   kappa)``, ``z = r / sigma_r``, alarm at ``S > H``;
3. attribution of a residual alarm: from the last tick its CUSUM was 0 (the anchor, when
   both sources agreed) each source is compared with its anchor dead-reckoned with the gap
   rate, ``d_X = X - X_anchor - int c``; the source with ``|d_X| / sigma_dX > 3`` and more
   than twice the other's is condemned; else they disagree and the stage cannot tell which
   is right: a safe stop. So a spoofed V2V position (a jump in B, none in A) condemns V2V
   and the radar is kept.

Handling. A condemned source stays condemned for the rest of the run (latched, DEGRADED):
the law, the fallback and the supervisor get the other source's gap, and when V2V is
condemned the predecessor's position in the law's view is replaced by the radar's
``p_i + L_{i-1} + A``. With neither source trusted (both condemned, the remaining one
missing, or an ambiguous alarm) the vehicle makes a safe stop: it commands ``-safety.decel``
until the end (latched); the stage returns NaN and the caller never feeds it on. While
both are trusted the law gets the radar's reading unchanged, so a fault-free run with the
check on is the run without it, bit for bit, unless a false alarm occurs.

Detection bounds (:func:`detection_bound`; ``n_H(mu, s, H)`` is the smallest ``n`` with
``n mu - 4 s sqrt(n) >= H``, so a CUSUM with drift ``mu`` and per-tick std ``s`` has crossed
``H`` after ``n_H`` ticks with probability ``>= 1 - 3e-5``; one tick more for the onset's
alignment with the tick grid):

- dropout: 1 tick; stuck: ``stuck_ticks`` ticks;
- bias ``b``: 1 tick when ``(|b| - 4 sigma_e)^2 / sigma_e^2 > H_v + k_v`` (the innovation
  test), else ``n_H(|b|/sigma_r - kappa, 1, H)`` ticks (the residual);
- noise burst of std ``s``: ``rho = 1 + 2 s^2 / sigma_e^2``, ``n_H(rho - k_v, sqrt(2) rho,
  H_v)`` ticks (detectable when ``rho > k_v``);
- spoof offset ``o``: ``n_H(|o|/sigma_r - kappa, 1, H)`` ticks.

False alarms (:func:`false_alarm_interval`): the residual CUSUM's mean run length under no
fault is ``ARL0 = (e^{2 kappa b} - 2 kappa b - 1) / (2 kappa^2)``, ``b = H + 1.166``, per side
(Siegmund), i.e. ``ARL0 / 2`` ticks two-sided; with the defaults (``H = 12``, ``kappa = 0.5``)
``5.2e5`` ticks, 1.4 h at 100 Hz, about 14 h at 10 Hz. The variance CUSUM's is far longer
(one tick alone needs ``e^2 > (H_v + k_v) sigma_e^2``, ``|n| > 6.6``). The bound assumes white
residuals: sensor noise drawn per step, as in the simulator.

The stage is pure and compiled (``inline="always"``): the native kernel, the shared
pipeline (SUMO) and the runtime's vehicle (:mod:`platoonlab.runtime.supervisor`) call
:func:`check` and :func:`v2v_gap`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.jit import njit

F = npt.NDArray[np.float64]

PARAMS = (
    "sigma_gap", "sigma_speed", "sigma_accel", "floor", "threshold", "drift",
    "variance_threshold", "variance_drift", "stuck_ticks", "max_age", "gap_bias",
    "speed_bias", "decel",
)  # fmt: skip
"""Columns of a vehicle's parameter row (:func:`vehicle_rows`)."""
(SIG_G, SIG_V, SIG_A, FLOOR, H, KAPPA, VAR_H, VAR_K, STUCK_N, MAX_AGE, GAP_BIAS, SPEED_BIAS,
 DECEL) = range(len(PARAMS))  # fmt: skip

STATE = (
    "prev_a", "prev_c", "has_prev", "stuck", "var_s", "s_pos", "s_neg",
    "anc_pos_a", "anc_pos_b", "anc_pos_d", "anc_neg_a", "anc_neg_b", "anc_neg_d",
    "radar_t", "radar_why", "v2v_t", "v2v_why", "stop_t", "stop_why", "held", "held_start",
)  # fmt: skip
"""Columns of a vehicle's state row (:func:`fresh_state`); ``*_t`` NaN until it happens."""
(PREV_A, PREV_C, HAS_PREV, STUCK, VAR_S, S_POS, S_NEG, AP_A, AP_B, AP_D, AN_A, AN_B, AN_D,
 RADAR_T, RADAR_WHY, V2V_T, V2V_WHY, STOP_T, STOP_WHY, HELD, HELD_START) = range(
    len(STATE)
)  # fmt: skip
N_STATE = len(STATE)
EVENTS = (RADAR_T, RADAR_WHY, V2V_T, V2V_WHY, STOP_T, STOP_WHY)
"""The state columns an engine reports, contiguous from RADAR_T (:func:`events`)."""
N_EVENTS = len(EVENTS)

TESTS = ("", "dropout", "stuck", "innovation", "residual", "ambiguous", "no source")
"""Names of the tests by code (``*_why``)."""
T_DROPOUT, T_STUCK, T_INNOV, T_RESID, T_AMBIG, T_NONE = range(1, len(TESTS))
ATTRIBUTE = 3.0
"""Standard deviations a source must deviate from its anchor to be condemned."""
DOMINANCE = 2.0
"""... and how many times the other source's deviation."""
SIEGMUND = 1.166
"""Siegmund's correction of the threshold (Basseville and Nikiforov, eq. 5.2.44)."""
CONFIDENCE = 4.0
"""Standard deviations of the detection bound (probability >= 1 - 3e-5 per fault)."""


def vehicle_rows(config: Config) -> F:
    """The (N, len(PARAMS)) rows of ``config``'s vehicles (the leader's is never read)."""
    s, g = config.sensors, config.gap_check
    row = np.array(
        [
            s.gap_noise, s.speed_noise, s.accel_noise, g.floor, g.threshold, g.drift,
            g.variance_threshold, g.variance_drift, g.stuck_ticks, g.max_age, s.gap_bias,
            s.speed_bias, config.safety.decel,
        ],
        dtype=np.float64,
    )  # fmt: skip
    return np.tile(row, (config.n, 1))


@njit(cache=True)
def fresh_state(n: int) -> F:
    """The (N, len(STATE)) state before the first tick."""
    st = np.zeros((n, N_STATE))
    for i in range(n):
        st[i, RADAR_T] = np.nan
        st[i, V2V_T] = np.nan
        st[i, STOP_T] = np.nan
        st[i, HELD_START] = np.nan
    return st


@njit(cache=True, inline="always")
def v2v_gap(
    rx: Any, lk: int, t: float, rx_ts: Any, offset: float, p_own: float, length_pred: float
) -> tuple[float, float]:
    """Source B [m] and its age [s] from the held state ``rx[lk]`` (p, v, a, u) of the link
    from the predecessor sampled at ``rx_ts[lk]``, ``offset`` [m] added to its position
    (a spoof), the own position ``p_own`` [m] and the predecessor's length [m]; NaN and inf
    when there is no such link (``lk < 0``)."""
    if lk < 0:
        return math.nan, math.inf
    age = max(t - rx_ts[lk], 0.0)
    p_pred = rx[lk, 0] + offset + rx[lk, 1] * age + 0.5 * rx[lk, 2] * age * age
    return float(p_pred - p_own - length_pred), float(age)


@njit(cache=True, inline="always")
def _condemn(gs: Any, i: int, col: int, t: float, why: int) -> None:
    if math.isnan(gs[i, col]):
        gs[i, col] = t
        gs[i, col + 1] = float(why)


@njit(cache=True, inline="always")
def _attribute(i: int, gp: Any, gs: Any, t: float, a: float, b: float, s_b2: float, o: int) -> None:
    """Condemn the source that moved away from the anchor at column ``o`` (module doc, 3)."""
    s_g = gp[i, SIG_G]
    f0 = gp[i, FLOOR]
    d = gs[i, o + 2]
    e_a = abs(a - gs[i, o] - d) / math.sqrt(2.0 * s_g * s_g + f0 * f0)
    e_b = abs(b - gs[i, o + 1] - d) / math.sqrt(2.0 * (s_b2 + f0 * f0))
    if e_a > ATTRIBUTE and e_a > DOMINANCE * e_b:
        _condemn(gs, i, RADAR_T, t, T_RESID)
    elif e_b > ATTRIBUTE and e_b > DOMINANCE * e_a:
        _condemn(gs, i, V2V_T, t, T_RESID)
    else:
        _condemn(gs, i, STOP_T, t, T_AMBIG)


@njit(cache=True, inline="always")
def _radar_tests(i: int, gp: Any, gs: Any, t: float, a: float, c: float, step_c: float) -> None:
    """Test 1 of the module docstring on the reading ``a`` [m] (gap rate ``c`` [m/s], its
    integral over the tick ``step_c`` [m])."""
    if not math.isfinite(a):
        _condemn(gs, i, RADAR_T, t, T_DROPOUT)
        return
    if gs[i, HAS_PREV] > 0.0:
        prev = gs[i, PREV_A]
        s_g = gp[i, SIG_G]
        moving = s_g > 0.0 or c != 0.0 or gs[i, PREV_C] != 0.0
        gs[i, STUCK] = gs[i, STUCK] + 1.0 if (a == prev and moving) else 0.0
        if gs[i, STUCK] >= gp[i, STUCK_N] - 1.0:
            _condemn(gs, i, RADAR_T, t, T_STUCK)
        e = a - prev - step_c
        var_e = 2.0 * s_g * s_g + gp[i, FLOOR] * gp[i, FLOOR]
        gs[i, VAR_S] = max(0.0, gs[i, VAR_S] + e * e / var_e - gp[i, VAR_K])
        if gs[i, VAR_S] > gp[i, VAR_H]:
            _condemn(gs, i, RADAR_T, t, T_INNOV)
    gs[i, PREV_A] = a
    gs[i, HAS_PREV] = 1.0


@njit(cache=True, inline="always")
def check(
    i: int, gp: Any, gs: Any, t: float, dt_c: float, a: float, b: float, age: float, c: float
) -> float:
    """The gap [m] follower ``i``'s law gets at tick ``t`` from the radar reading ``a`` and
    source B ``b`` of ``age`` [s] (:func:`v2v_gap`), gap rate ``c`` [m/s], ``dt_c`` [s] since
    the last tick; NaN in a safe stop (module docstring). Updates ``gs[i]``."""
    c_prev = gs[i, PREV_C] if gs[i, HAS_PREV] > 0.0 else c
    step_c = 0.5 * (c + c_prev) * dt_c
    if math.isnan(gs[i, RADAR_T]):
        _radar_tests(i, gp, gs, t, a, c, step_c)
    radar_ok = math.isnan(gs[i, RADAR_T])
    v2v_ok = math.isnan(gs[i, V2V_T])
    b_ok = math.isfinite(b) and age <= gp[i, MAX_AGE]
    if radar_ok and v2v_ok and b_ok and math.isnan(gs[i, STOP_T]):
        s_g = gp[i, SIG_G]
        s_b2 = (gp[i, SIG_V] * age) ** 2 + (0.5 * gp[i, SIG_A] * age * age) ** 2
        f0 = gp[i, FLOOR]
        for o in (AP_A, AN_A):
            if not math.isfinite(gs[i, o + 1]):  # no anchor yet: B was missing
                gs[i, o] = a
                gs[i, o + 1] = b
                gs[i, o + 2] = 0.0
        z = (a - b - (gp[i, GAP_BIAS] - gp[i, SPEED_BIAS] * age)) / math.sqrt(
            s_g * s_g + s_b2 + f0 * f0
        )
        gs[i, AP_D] += step_c
        gs[i, AN_D] += step_c
        gs[i, S_POS] = max(0.0, gs[i, S_POS] + z - gp[i, KAPPA])
        gs[i, S_NEG] = max(0.0, gs[i, S_NEG] - z - gp[i, KAPPA])
        if gs[i, S_POS] > gp[i, H]:
            _attribute(i, gp, gs, t, a, b, s_b2, AP_A)
        elif gs[i, S_NEG] > gp[i, H]:
            _attribute(i, gp, gs, t, a, b, s_b2, AN_A)
    else:
        gs[i, S_POS] = 0.0
        gs[i, S_NEG] = 0.0
    for o, s in ((AP_A, S_POS), (AN_A, S_NEG)):
        if gs[i, s] == 0.0:
            gs[i, o] = a
            gs[i, o + 1] = b
            gs[i, o + 2] = 0.0
    gs[i, PREV_C] = c
    if not math.isnan(gs[i, STOP_T]):
        return math.nan
    if math.isnan(gs[i, RADAR_T]):
        return a
    if math.isnan(gs[i, V2V_T]) and b_ok:
        return b
    _condemn(gs, i, STOP_T, t, T_NONE)
    return math.nan


@njit(cache=True, inline="always")
def v2v_condemned(gs: Any, i: int) -> bool:
    """Is follower ``i``'s V2V position condemned (its view gets the radar's)?"""
    return not math.isnan(gs[i, V2V_T])


# ------------------------------------------------------------------ bounds (module doc)
def _ticks(mu: float, s: float, h: float) -> float:
    """``n_H``: the smallest n with ``n mu - CONFIDENCE s sqrt(n) >= h`` (inf if mu <= 0)."""
    if mu <= 0.0:
        return math.inf
    root = (CONFIDENCE * s + math.sqrt((CONFIDENCE * s) ** 2 + 4.0 * mu * h)) / (2.0 * mu)
    return float(math.ceil(root * root))


def sigmas(config: Config, age: float) -> tuple[float, float]:
    """``sigma_e`` and ``sigma_r`` [m] of ``config`` for V2V data ``age`` [s] old."""
    s, g = config.sensors, config.gap_check
    sig_e = math.sqrt(2.0 * s.gap_noise**2 + g.floor**2)
    s_b2 = (s.speed_noise * age) ** 2 + (0.5 * s.accel_noise * age * age) ** 2
    return sig_e, math.sqrt(s.gap_noise**2 + s_b2 + g.floor**2)


def detection_bound(config: Config, kind: str, size: float, age: float, period: float) -> float:
    """The time [s] within which a fault of ``kind`` and ``size`` is detected (module
    docstring), at controller period ``period`` [s] and V2V data ``age`` [s] old; inf when
    the fault is too small for the tests."""
    g = config.gap_check
    sig_e, sig_r = sigmas(config, age)
    if kind == "dropout":
        ticks = 1.0
    elif kind == "stuck":
        ticks = float(g.stuck_ticks)
    elif kind == "bias" and (abs(size) - CONFIDENCE * sig_e) ** 2 / sig_e**2 > (
        g.variance_threshold + g.variance_drift
    ):
        ticks = 1.0
    elif kind in ("bias", "spoof"):
        ticks = _ticks(abs(size) / sig_r - g.drift, 1.0, g.threshold)
    elif kind == "noise":
        rho = 1.0 + 2.0 * size * size / sig_e**2
        ticks = _ticks(rho - g.variance_drift, math.sqrt(2.0) * rho, g.variance_threshold)
    else:
        raise ValueError(f"no fault kind {kind!r}")
    return (ticks + 1.0) * period


def false_alarm_interval(config: Config) -> float:
    """The residual CUSUM's mean run length without faults [ticks], two-sided (Siegmund)."""
    g = config.gap_check
    k = g.drift
    b = g.threshold + SIEGMUND
    return (math.exp(2.0 * k * b) - 2.0 * k * b - 1.0) / (2.0 * k * k) / 2.0


# ------------------------------------------------------------------ events (reporting)
SOURCES = ((RADAR_T, "radar"), (V2V_T, "v2v"), (STOP_T, "safe stop"))
"""The event columns and what they mean: a source condemned, or the safe stop."""


def detection_events(config: Config, det: F) -> list[dict[str, Any]]:
    """The events of one run from its (N, N_EVENTS) detections (:data:`EVENTS` columns):
    ``{vehicle, condemned, test, detected [s], kind, onset [s], delay [s]}`` in time order,
    ``kind``, ``onset`` and ``delay`` those of the vehicle's latest fault begun by then
    (None for a false alarm)."""
    out: list[dict[str, Any]] = []
    for i in range(1, det.shape[0]):
        for col, what in SOURCES:
            t = float(det[i, col - RADAR_T])
            if math.isnan(t):
                continue
            begun = [f for f in config.faults if f.vehicle == i and f.start <= t + 1e-9]
            fault = max(begun, key=lambda f: f.start, default=None)
            out.append(
                {
                    "vehicle": i,
                    "condemned": what,
                    "test": TESTS[int(det[i, col - RADAR_T + 1])],
                    "detected": t,
                    "kind": None if fault is None else fault.kind,
                    "onset": None if fault is None else fault.start,
                    "delay": None if fault is None else t - fault.start,
                }
            )
    return sorted(out, key=lambda e: (e["detected"], e["vehicle"]))


def event_line(e: dict[str, Any]) -> str:
    """One event as a report line."""
    head = f"vehicle {e['vehicle']}: {e['condemned']} at {e['detected']:.2f} s ({e['test']})"
    if e["kind"] is None:
        return head + ", a false alarm (no fault injected)"
    return head + f", {e['kind']} fault from {e['onset']:.2f} s, delay {e['delay']:.2f} s"
