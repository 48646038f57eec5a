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
    each signal (observed on 300 random scenarios: up to 3e-6 relative in u, 1e-6 m of
    spacing error; ACC identical states).
``plant``: the native engine (exact ZOH of ``τ a' + a = u``) against the co-simulation
    with our law (CC's backward-Euler lag ``α = dt / (τ + dt)`` and SUMO's ballistic
    position update). Per step the lag's gain differs by ``(dt/τ)^2 / 2`` and its response
    lags by about dt/2, so speeds, accelerations and commands differ by O(dt/τ) of their
    peak, and positions and spacing errors by at most a time shift of dt times the
    largest speed change. Tolerance: ``max(3%, 1.5 dt/τ_min)`` of each signal's peak +
    1e-3 in its unit, plus ``dt max|v - v(0)|`` [m] for p and spacing_error.

Where the two laws must differ (documented, excluded by :func:`window`): when a vehicle
comes to rest, SUMO clips its speed at 0 within the step, and Plexe's record (the command
it broadcasts and PLOEG's integrator state) becomes the acceleration SUMO realised,
``-v/dt`` in the last step and 0 at rest, while our law broadcasts and integrates the
command it sent (the native engine's no-reverse rule holds the vehicle instead). Active
``accel_limits`` differ the same way (Plexe integrates the clamped command). ACC, being
static, agrees through stops too.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from platoonlab.config import Config, parse
from platoonlab.sim.result import SimulationResult

SIGNALS = ("p", "v", "a", "u", "spacing_error")

LAW_RTOL = 1e-5  # same law, same plant: Plexe's 6-digit parameter strings, 2 ε [-]
LAW_ATOL = 1e-5
PLANT_RTOL = 0.03  # backward-Euler lag and SUMO's position update vs exact ZOH [-]
PLANT_ATOL = 1e-3


def plant_rtol(config: Config) -> float:
    """The plant comparison's relative tolerance: ``max(PLANT_RTOL, 1.5 dt/τ_min)``
    (the lags differ by O(dt/τ), see the module docstring)."""
    tau = min(veh.tau for veh in config.vehicles)
    return max(PLANT_RTOL, 1.5 * config.sim.dt / tau)


def window(*runs: SimulationResult) -> int:
    """Samples to compare: up to and excluding the first step at which any vehicle of any
    run comes to rest after moving (see the module docstring)."""
    m = min(len(r.t) for r in runs)
    for r in runs:
        v = r.v[:m]
        stops = np.nonzero(np.any((v[1:] <= 0.0) & (v[:-1] > 0.0), axis=1))[0]
        if stops.size:
            m = min(m, int(stops[0]) + 1)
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
) -> Agreement:
    """Agreement of ``other`` with ``ref`` over their first ``samples`` (default: all
    common ones), followers' spacing errors and every vehicle's p, v, a, u; ``shift`` [s]
    adds ``shift max|v - v(0)|`` to the tolerance of positions and spacing errors."""
    m = min(len(ref.t), len(other.t)) if samples is None else samples
    diff, peak, tol = {}, {}, {}
    dv = float(np.max(np.abs(ref.v[:m] - ref.v[0])))
    for s in SIGNALS:
        x = getattr(ref, s)[:m]
        y = getattr(other, s)[:m]
        if s == "u":  # the last command is never applied
            x, y = x[:-1], y[:-1]
        if s == "p":  # positions: relative to the start, as they grow without bound
            x, y = x - x[0], y - y[0]
        d = np.abs(x - y)
        diff[s] = float(np.nanmax(d))
        peak[s] = float(np.nanmax(np.abs(x)))
        tol[s] = atol + rtol * peak[s] + (shift * dv if s in ("p", "spacing_error") else 0.0)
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


def cross_validate_law(config: Config) -> Agreement:
    """Our law in SUMO against Plexe's in SUMO (see the module docstring)."""
    from platoonlab.sumo.engine import SumoOptions, simulate
    from platoonlab.sumo.plexe import check_expressible

    check_expressible(config)  # before SUMO starts
    ours = simulate(config, SumoOptions(driver="platoonlab"))
    plexe = simulate(config, SumoOptions(driver="plexe"))
    kind = config.controller_cls.kind
    return compare(
        f"{kind}: platoonlab law vs Plexe in SUMO CC", plexe, ours, LAW_RTOL, LAW_ATOL,
        samples=window(plexe, ours),
    )  # fmt: skip


def cross_validate_plant(config: Config) -> Agreement:
    """The native engine against the co-simulation (see the module docstring)."""
    from platoonlab.sim import simulate as native
    from platoonlab.sumo.engine import simulate

    ref, cosim = native(config), simulate(config)
    return compare(
        "native engine vs SUMO co-simulation", ref, cosim, plant_rtol(config), PLANT_ATOL,
        shift=config.sim.dt, samples=window(ref, cosim),
    )  # fmt: skip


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
