"""Cross-validation: our controllers against Plexe's in SUMO, and the native engine
against the co-simulation.

Two comparisons, each an :class:`Agreement` of trajectories within stated tolerances:

``law``: our ``ploeg`` / ``acc`` law driving SUMO's CC model (``driver = "platoonlab"``)
    against Plexe's PLOEG / ACC inside the same CC model (``driver = "plexe"``), same
    gains, same leader profile, same plant. Both laws are the same equations discretised
    the same way (PLOEG: forward Euler of Ploeg et al. 2011 eq. (9) over dt; ACC:
    Rajamani 2012 eq. 6.18 as Plexe writes it, with λ = kp h and kv = 1/h), so they agree
    up to the text interface: Plexe's parameter strings carry 6 significant digits
    (``ParBuffer``), which rounds the predecessor's command fed to PLOEG and the commands
    read back by ~5e-6 relative. Tolerance: 1e-5 in each signal's unit + 1e-5 of its peak
    (observed: ACC identical states, PLOEG ~1e-6).
``plant``: the native engine (exact ZOH of ``τ a' + a = u``) against the co-simulation
    with our law (CC's backward-Euler lag ``α = dt / (τ + dt)`` and SUMO's ballistic
    position update). Per step the lag's gain differs by ``(dt/τ)^2 / 2`` and its response
    lags by about dt/2, so speeds, accelerations and commands differ by O(dt/τ) of their
    peak, and positions and spacing errors by at most a time shift of dt times the
    largest speed change. Tolerance: 3% of each signal's peak + 1e-3 in its unit, plus
    ``dt max|v - v(0)|`` [m] for p and spacing_error (dt = 0.01 s, τ >= 0.5 s; observed on
    the paper's config: 1.2 mm of spacing error against 29 mm allowed, 1.8e-3 m/s^2 of
    acceleration against 7.7e-3).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from platoonlab.config import Config, parse
from platoonlab.sim.result import SimulationResult

SIGNALS = ("p", "v", "a", "u", "spacing_error")

LAW_RTOL = 1e-5  # same law, same plant: Plexe's 6-digit parameter strings only [-]
LAW_ATOL = 1e-5
PLANT_RTOL = 0.03  # backward-Euler lag and SUMO's position update vs exact ZOH [-]
PLANT_ATOL = 1e-3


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
) -> Agreement:
    """Agreement of ``other`` with ``ref`` over their common samples, followers' spacing
    errors and every vehicle's p, v, a, u; ``shift`` [s] adds ``shift max|v - v(0)|`` to
    the tolerance of positions and spacing errors."""
    m = min(len(ref.t), len(other.t))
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

    ours = simulate(config, SumoOptions(driver="platoonlab"))
    plexe = simulate(config, SumoOptions(driver="plexe"))
    kind = config.controller_cls.kind
    return compare(f"{kind}: platoonlab law vs Plexe in SUMO CC", plexe, ours, LAW_RTOL, LAW_ATOL)


def cross_validate_plant(config: Config) -> Agreement:
    """The native engine against the co-simulation (see the module docstring)."""
    from platoonlab.sim import simulate as native
    from platoonlab.sumo.engine import simulate

    return compare(
        "native engine vs SUMO co-simulation",
        native(config),
        simulate(config),
        PLANT_RTOL,
        PLANT_ATOL,
        shift=config.sim.dt,
    )
