"""Cross-validation: our controllers against Plexe's in SUMO, and the native engine
against the co-simulation.

Two comparisons, each an :class:`Agreement` of trajectories within stated tolerances, over
the window in which every vehicle moves or sits still from the start (:func:`window`):

``law``: our ``ploeg`` / ``acc`` law driving SUMO's CC model (``driver = "platoonlab"``)
    against Plexe's PLOEG / ACC inside the same CC model (``driver = "plexe"``), same
    gains, same leader profile, same plant, the predecessor's command fed with the
    config's delay. Both laws read the same signals (radar gap and gap rate, own speed and
    acceleration, PLOEG: the received ``u_{i-1}``) and are discretised the same way
    (PLOEG: forward Euler of Ploeg et al. 2011 eq. (9) over dt; ACC: Rajamani 2012
    eq. 6.18 as Plexe writes it, with λ = kp h and kv = 1/h), so they differ only by the
    text interface: Plexe's parameter strings carry 6 significant digits (``ParBuffer``),
    a relative rounding ε <= 5e-6 of the command read back (the recorded ``u``) and of the
    ``u_{i-1}`` fed to PLOEG. The first is at most ε·peak(u); the second is an input
    disturbance δ <= ε·peak(u) per link which a stable follower loop turns into a
    spacing-error change of δ/kp at low frequency (``E/δ = -1/(τ s^3 + s^2 + kd s + kp)``),
    i.e. ~1e-5·peak(u) for kp >= 0.1 per link. Tolerance: ``LAW_ATOL + LAW_RTOL·peak`` in
    each signal, times ``w_i`` (below). Observed on random scenarios: up to 5e-6 relative
    in u (the read-back), 1e-6 m of spacing error; ACC's states identical.
``plant``: the native engine (exact ZOH of ``τ a' + a = u``) against the co-simulation
    with our law (CC's backward-Euler lag ``α = dt / (τ + dt)`` and SUMO's ballistic
    position update). Per step the lag's gain differs by ``(dt/τ)^2 / 2`` and its response
    lags by about dt/2, so speeds, accelerations and commands differ by O(dt/τ) of their
    peak, and positions and spacing errors by at most a time shift of dt times the
    largest speed change. Vehicle ``i``'s tolerance: ``max(3%, 1.5 dt/τ_min) w_i`` of its
    own peak + 1e-3 in the signal's unit, plus a time shift of dt of every trajectory
    (:func:`compare`: ``dt Δv_i`` [m] for p, ``dt (Δv_{i-1} + Δv_i + h_i max|a_i|)`` for
    spacing_error, ``dt max|dx_i/dt|`` for v, a and u), where ``w_i``
    (:func:`weights`) counts the local differences of the vehicles ahead that reach
    ``i``, amplified by the string gain ``||Γ||∞`` when it
    exceeds 1. From rest SUMO starts a vehicle at 1 mm/s at least (:data:`SUMO_V_MIN`),
    which :func:`standstill_allowance` adds.

The law comparison uses the same weights ``w_i`` (each link adds its rounding). The
leader's record fed to Plexe carries the command it was given, as our channel does
(SUMO's record would carry what it realised, see below).

Where the two laws must differ (documented, excluded by :func:`window`): when a vehicle
comes to rest, SUMO clips its speed at 0 within the step, and Plexe's record (the command
it broadcasts and PLOEG's integrator state) becomes the acceleration SUMO realised,
``-v/dt`` in the last step and 0 at rest, while our law broadcasts and integrates the
command it sent (the native engine's no-reverse rule holds the vehicle instead). A command
at the CC model's bounds (``accel_limits``, else ±20 m/s^2) differs the same way: Plexe
records, broadcasts and (PLOEG) integrates the clamped command. ACC's states, being
static, agree through both; only its recorded command differs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config, parse
from platoonlab.sim.result import SimulationResult

SIGNALS = ("p", "v", "a", "u", "spacing_error")

LAW_RTOL = 1e-5  # same law, same plant: Plexe's 6-digit parameter strings, 2 ε [-]
LAW_ATOL = 1e-5
PLANT_RTOL = 0.03  # backward-Euler lag and SUMO's position update vs exact ZOH [-]
PLANT_ATOL = 1e-3


OMEGA = np.logspace(-3, 2, 2000)  # frequency grid of string_gain [rad/s]


def string_gain(config: Config) -> float:
    """``max_i ||Γ_i||∞`` of a predecessor-following ``ploeg`` or ``acc`` platoon (1 for
    another law): the transfer ``Γ = P_i / P_{i-1}`` from the linearisations with
    ``D = τ s^3 + s^2`` (eq. ``vehicel_model``) and the delay θ on ``u_{i-1}``:
    PLOEG ``[kp + kd s + e^{-θs} D] / [(1 + h s)(D + kp + kd s)]``, ACC
    ``(kp + kv s) / (D + kp + (kv + kp h) s)``."""
    kind = config.controller_cls.kind
    if kind not in ("ploeg", "acc"):
        return 1.0
    s = 1j * OMEGA
    worst = 0.0
    for veh in config.vehicles[1:]:
        g = veh.gains
        d = veh.tau * s**3 + s**2
        if kind == "ploeg":
            fb = g.kp + g.kd * s  # type: ignore[attr-defined]
            gam = (fb + np.exp(-config.delay * s) * d) / ((1 + veh.headway * s) * (d + fb))
        else:
            h = g.headway if g.headway is not None else veh.headway  # type: ignore[attr-defined]
            fb = g.kp + g.kv * s  # type: ignore[attr-defined]
            gam = fb / (d + fb + g.kp * h * s)  # type: ignore[attr-defined]
        worst = max(worst, float(np.max(np.abs(gam))))
    return worst


def plant_rtol(config: Config) -> float:
    """The plant comparison's relative tolerance per vehicle of its own: ``max(PLANT_RTOL,
    1.5 dt/τ_min)`` (the lags differ by O(dt/τ))."""
    tau = min(veh.tau for veh in config.vehicles)
    return max(PLANT_RTOL, 1.5 * config.sim.dt / tau)


def weights(config: Config) -> npt.NDArray[np.float64]:
    """Per vehicle, how many local differences reach it: vehicle ``i`` carries its own and
    those of the ``i - 1`` followers ahead of it (the leader is the same in both runs),
    each amplified by at most ``max(1, ||Γ||∞)`` per vehicle on the way
    (:func:`string_gain`): ``w_i = Σ_{j<i} g^j <= i g^(i-1)``, ``w_0 = 1``."""
    g = max(1.0, string_gain(config))
    w = np.ones(config.n)
    for i in range(1, config.n):
        w[i] = sum(g**j for j in range(i))
    return w


SUMO_V_MIN = 1e-3
"""SUMO's smallest speed of a vehicle that moves off [m/s] (observed on 1.28: the leader
at rest commanded 0 < u < SUMO_V_MIN/dt reaches 1 mm/s in its first steps, i.e. it is
accelerated by up to 0.1 m/s^2 at dt = 0.01 s, where the native engine applies u)."""


def standstill_allowance(config: Config) -> dict[str, float]:
    """The plant tolerance's allowance for SUMO's start from rest (:data:`SUMO_V_MIN`),
    when any vehicle starts at rest: a speed excess of at most ``SUMO_V_MIN`` [m/s] that
    the leader keeps for the run (``SUMO_V_MIN T`` [m] of position and spacing error),
    and the lag's response to the excess command, ``SUMO_V_MIN / τ_min`` [m/s^2]."""
    from platoonlab.scenario import initial_state

    _p0, v0 = initial_state(config)
    if float(np.min(v0)) > 0.0:
        return {}
    tau = min(veh.tau for veh in config.vehicles)
    dist = SUMO_V_MIN * config.sim.duration
    return {"p": dist, "spacing_error": dist, "v": SUMO_V_MIN, "a": SUMO_V_MIN / tau,
            "u": SUMO_V_MIN / tau}  # fmt: skip


def window(*runs: SimulationResult) -> int:
    """Samples to compare: up to and excluding the first step at which, in any run, a
    vehicle comes to rest after moving or a command reaches the CC model's bounds
    (``accel_limits``, else ±:data:`platoonlab.sumo.cc.LIMIT`), where Plexe's record and
    PLOEG's state become what SUMO realised (see the module docstring)."""
    from platoonlab.sumo.cc import LIMIT

    m = min(len(r.t) for r in runs)
    for r in runs:
        v, u = r.v[:m], r.u[:m]
        limits = [veh.accel_limits or (-LIMIT, LIMIT) for veh in r.config.vehicles]
        lo = np.array([max(lim[0], -LIMIT) for lim in limits])
        hi = np.array([min(lim[1], LIMIT) for lim in limits])
        stops = np.any((v[1:] <= 0.0) & (v[:-1] > 0.0), axis=1)
        bound = np.any((u <= lo) | (u >= hi), axis=1)
        for k in (np.nonzero(stops)[0] + 1, np.nonzero(bound)[0]):
            if k.size:
                m = min(m, int(k[0]))
    return m


@dataclass(frozen=True)
class Agreement:
    """How far two runs of one scenario are apart: per signal the largest absolute
    difference over time and vehicles, the peak of the reference and the tolerance
    ``atol + rtol * peak`` (SI units of each signal)."""

    name: str
    max_diff: dict[str, float]
    peak: dict[str, float]
    tolerance: dict[str, float]

    @property
    def ok(self) -> bool:
        return all(self.max_diff[s] <= self.tolerance[s] for s in self.max_diff)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "ok": self.ok,
            "max_diff": self.max_diff,
            "peak": self.peak,
            "tolerance": self.tolerance,
        }

    def __str__(self) -> str:
        rows = [f"{self.name}: {'agree' if self.ok else 'DISAGREE'}"]
        for s in self.max_diff:
            rows.append(
                f"  {s:>14}: max |diff| {self.max_diff[s]:.3g} (peak {self.peak[s]:.3g},"
                f" tolerance {self.tolerance[s]:.3g})"
            )
        return "\n".join(rows)


def compare(
    name: str,
    ref: SimulationResult,
    other: SimulationResult,
    rtol: float,
    atol: float,
    shift: float = 0.0,
    samples: int | None = None,
    extra: dict[str, float] | None = None,
    weight: npt.NDArray[np.float64] | None = None,
) -> Agreement:
    """Agreement of ``other`` with ``ref`` over their first ``samples`` (default: all
    common ones), followers' spacing errors and every vehicle's p, v, a, u, vehicle by
    vehicle: vehicle ``i``'s largest difference against ``atol + rtol peak_i`` with its own
    peak (a string-unstable platoon amplifies signals and differences alike). ``shift``
    [s] allows for a time shift of each trajectory: ``shift max|v_i - v_i(0)|`` for
    positions, ``shift (Δv_{i-1} + Δv_i + h_i max|a_i|)`` for spacing errors (with
    ``Δv = max|v - v(0)|``) and ``shift max|dx_i/dt|`` for v, a and u,
    ``extra`` a signal's further allowance in its unit, ``weight`` (N,) multiplies each
    vehicle's ``rtol`` (:func:`weights`). Each signal reports its worst vehicle (largest
    difference / tolerance)."""
    m = min(len(ref.t), len(other.t)) if samples is None else samples
    diff, peak, tol = {}, {}, {}
    dv = np.max(np.abs(ref.v[:m] - ref.v[0]), axis=0)
    wt = np.ones(ref.v.shape[1]) if weight is None else weight
    for s in SIGNALS:
        x = getattr(ref, s)[:m]
        y = getattr(other, s)[:m]
        if s == "u":  # the last command is never applied
            x, y = x[:-1], y[:-1]
        if s == "p":  # positions: relative to the start, as they grow without bound
            x, y = x - x[0], y - y[0]
        first = 1 if s == "spacing_error" else 0  # the leader has none
        d = np.max(np.abs(x - y)[:, first:], axis=0)
        pk = np.max(np.abs(x)[:, first:], axis=0)
        t = atol + rtol * wt[first:] * pk + (extra or {}).get(s, 0.0)
        if s == "p":
            t = t + shift * dv
        elif s == "spacing_error":  # e_i = p_{i-1} - p_i - L - h_i v_i, each shifted
            h = np.array([veh.headway for veh in ref.config.vehicles[1:]])
            amax = np.max(np.abs(ref.a[:m, 1:]), axis=0)
            t = t + shift * (dv[:-1] + dv[1:] + h * amax)
        elif shift > 0.0 and len(x) > 1:  # a time shift of `shift` [s]: shift max|dx/dt|
            rate = np.max(np.abs(np.diff(x, axis=0)), axis=0) / (ref.t[1] - ref.t[0])
            t = t + shift * rate[first:]
        w = int(np.argmax(d / t))
        diff[s], peak[s], tol[s] = float(d[w]), float(pk[w]), float(t[w])
    return Agreement(name=name, max_diff=diff, peak=peak, tolerance=tol)


def scenario(kind: str, vehicles: int = 5, duration: float = 40.0, dt: float = 0.01) -> Config:
    """The cross-validation scenario for Plexe's ``kind`` (``ploeg`` or ``acc``): a
    predecessor-following platoon cruising at 20 m/s at zero spacing error, τ = 0.5 s,
    Plexe's standstill gap of 2 m and default gains (PLOEG: h = 0.5 s, kp = 0.2, kd = 0.7,
    Plexe's defaults; ACC: h = 1.2 s, λ = 0.1, so kp = λ/h and kv = 1/h); the leader
    accelerates (+1 m/s^2 for 3 s), brakes (a half sine of -2 m/s^2) and oscillates."""
    h = 0.5 if kind == "ploeg" else 1.2
    gains: dict[str, Any] = (
        {"kind": "ploeg", "kp": 0.2, "kd": 0.7}
        if kind == "ploeg"
        else {"kind": "acc", "kp": 0.1 / h, "kv": 1.0 / h}
    )
    doc: dict[str, Any] = {
        "platoon": {"vehicles": vehicles, "topology": "pf"},
        "vehicle": {"tau": 0.5, "length": 4.0},
        "spacing": {"headway": h, "standstill": 2.0},
        "controller": gains,
        "leader": {
            "segments": [
                {"kind": "step", "start": 2.0, "end": 5.0, "value": 1.0},
                {"kind": "half-sine", "start": 10.0, "amplitude": -2.0, "omega": 1.0},
                {"kind": "sine", "start": 20.0, "end": 35.0, "amplitude": 0.5, "omega": 1.5},
            ]
        },
        "sim": {
            "duration": duration,
            "dt": dt,
            "initial": {"speeds": [20.0] * vehicles},
        },
    }
    return parse(doc)


def law_agreement(config: Config, plexe: SimulationResult, ours: SimulationResult) -> Agreement:
    """``ours`` against ``plexe`` within the law tolerance of ``config``."""
    kind = config.controller_cls.kind
    return compare(
        f"{kind}: platoonlab law vs Plexe in SUMO CC", plexe, ours, LAW_RTOL, LAW_ATOL,
        samples=window(plexe, ours), weight=weights(config),
    )  # fmt: skip


def plant_agreement(config: Config, ref: SimulationResult, cosim: SimulationResult) -> Agreement:
    """The co-simulation ``cosim`` against the native ``ref`` within the plant tolerance
    of ``config``."""
    return compare(
        "native engine vs SUMO co-simulation", ref, cosim, plant_rtol(config), PLANT_ATOL,
        shift=config.sim.dt, samples=window(ref, cosim), extra=standstill_allowance(config),
        weight=weights(config),
    )  # fmt: skip


def cross_validate_law(config: Config) -> Agreement:
    """Our law in SUMO against Plexe's in SUMO (see the module docstring)."""
    from platoonlab.sumo.engine import SumoOptions, simulate
    from platoonlab.sumo.plexe import check_expressible

    check_expressible(config)  # before SUMO starts
    ours = simulate(config, SumoOptions(driver="platoonlab"))
    plexe = simulate(config, SumoOptions(driver="plexe"))
    return law_agreement(config, plexe, ours)


def cross_validate_plant(config: Config) -> Agreement:
    """The native engine against the co-simulation (see the module docstring)."""
    from platoonlab.sim import simulate as native
    from platoonlab.sumo.engine import simulate

    return plant_agreement(config, native(config), simulate(config))


@dataclass(frozen=True)
class CrossValidation:
    """Both comparisons of one config: ``law`` (None when the config's law has no Plexe
    counterpart) and ``plant``."""

    law: Agreement | None
    plant: Agreement

    @property
    def ok(self) -> bool:
        return self.plant.ok and (self.law is None or self.law.ok)

    def to_dict(self) -> dict[str, Any]:
        return {
            "ok": self.ok,
            "law": None if self.law is None else self.law.to_dict(),
            "plant": self.plant.to_dict(),
        }

    def __str__(self) -> str:
        parts = [str(self.plant)] if self.law is None else [str(self.law), str(self.plant)]
        return "\n".join(parts)


def cross_validate(config: Config, law: bool = True) -> CrossValidation:
    """Both comparisons of ``config`` (``law=False``: the plant only). A config Plexe
    cannot run raises :class:`~platoonlab.errors.ConfigError` naming the key before any
    simulation starts."""
    if law:
        from platoonlab.sumo.plexe import check_expressible

        check_expressible(config)
    return CrossValidation(
        law=cross_validate_law(config) if law else None, plant=cross_validate_plant(config)
    )
