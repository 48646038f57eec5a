"""Random cross-validation scenarios: platoons Plexe's PLOEG and ACC can run.

A :class:`Scenario` is a handful of numbers (platoon size, lag, headway, gains, delay,
start, one leader manoeuvre) that :meth:`Scenario.config` turns into a config which
:func:`platoonlab.sumo.plexe.check_expressible` accepts: predecessor following, Plexe's
standstill gap of 2 m, no sensor noise, no loss, the own state undelayed. The Hypothesis
test of ``tests/sumo`` draws the numbers with its strategies, :func:`draw` with NumPy's
generator (``platoonlab crossval --random N``, ``bench/bench_crossval.py``).

Leader manoeuvres (``accel`` [m/s^2] its size, after ``start`` [s]): ``step`` (for 3 s),
``ramp`` (to ``accel`` over 3 s, back to 0), ``sine`` (ω = 0.8 rad/s for 12 s),
``half-sine`` (ω = 1 rad/s) and ``brake`` (to a stop at ``-|accel|``; from rest the
leader first speeds up at 1 m/s^2 for 4 s). From rest a manoeuvre only accelerates.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from platoonlab.config import Config, parse
from platoonlab.sumo.cc import PLEXE_STANDSTILL

PROFILES = ("step", "ramp", "sine", "half-sine", "brake")
KINDS = ("ploeg", "acc")
DT = 0.01  # [s]
LENGTH = 4.0  # vehicle length [m]

# Ranges drawn (SI units); the envelope, inside SUMO's CC limits.
VEHICLES = (2, 8)
TAU = (0.2, 1.5)  # [s]
HEADWAY = (0.3, 1.5)  # [s]
PLOEG_KP = (0.1, 0.6)
PLOEG_KD = (0.3, 1.0)
ACC_LAMBDA = (0.05, 0.5)  # Plexe's λ = kp h [1/s]
DELAY_STEPS = (0, 30)  # Δ / dt
SPEED = (5.0, 30.0)  # cruising start [m/s]
ACCEL = (0.3, 2.5)  # |manoeuvre| [m/s^2]
START = (0.5, 5.0)  # [s]
DURATION = 25.0  # [s]


@dataclass(frozen=True)
class Scenario:
    """One drawn cross-validation scenario (see the module docstring)."""

    kind: str
    vehicles: int
    tau: float
    headway: float
    gain_a: float  # ploeg: kp; acc: λ
    gain_b: float  # ploeg: kd; acc: unused (kv = 1/h)
    delay_steps: int
    speed: float  # initial speed of every vehicle [m/s]; 0: at rest
    profile: str
    accel: float  # [m/s^2], signed
    start: float  # [s]
    duration: float = DURATION

    def controller(self) -> dict[str, Any]:
        """The ``[controller]`` table."""
        if self.kind == "ploeg":
            gains = {"kind": "ploeg", "kp": self.gain_a, "kd": self.gain_b}
        else:
            gains = {"kind": "acc", "kp": self.gain_a / self.headway, "kv": 1.0 / self.headway}
        return {**gains, "delay_own_state": False}

    def segments(self) -> list[dict[str, Any]]:
        """``[[leader.segments]]``."""
        s, a = self.start, self.accel
        if self.profile == "step":
            return [{"kind": "step", "start": s, "end": s + 3.0, "value": a}]
        if self.profile == "ramp":
            return [
                {"kind": "ramp", "start": s, "end": s + 3.0, "value": a, "hold": False},
            ]
        if self.profile == "sine":
            return [{"kind": "sine", "start": s, "end": s + 12.0, "amplitude": a, "omega": 0.8}]
        if self.profile == "half-sine":
            return [{"kind": "half-sine", "start": s, "amplitude": a, "omega": 1.0}]
        out: list[dict[str, Any]] = []
        brake_at = s
        if self.speed == 0.0:
            out.append({"kind": "step", "start": s, "end": s + 4.0, "value": 1.0})
            brake_at = s + 6.0
        out.append({"kind": "brake-to-stop", "start": brake_at, "value": -abs(a)})
        return out

    def config(self) -> Config:
        """The scenario as a validated config."""
        n = self.vehicles
        doc: dict[str, Any] = {
            "platoon": {"vehicles": n, "topology": "pf"},
            "vehicle": {"tau": self.tau, "length": LENGTH},
            "spacing": {"headway": self.headway, "standstill": PLEXE_STANDSTILL},
            "controller": self.controller(),
            "comms": {"delay": round(self.delay_steps * DT, 10)},
            "leader": {"segments": self.segments()},
            "sim": {
                "duration": self.duration,
                "dt": DT,
                "initial": {"speeds": [self.speed] * n},
                "stop_on_collision": False,
            },
        }
        return parse(doc)

    def stable(self) -> bool:
        """Is one follower's loop internally stable (Routh-Hurwitz)? ACC always is in the
        drawn ranges; PLOEG's characteristic polynomial with the lag ``τ s^3 + s^2``
        (eq. ``vehicel_model``) is ``hτ s^4 + (h+τ) s^3 + (1+kd h) s^2 + (kd+kp h) s + kp``."""
        if self.kind != "ploeg":
            return True
        h, tau, kp, kd = self.headway, self.tau, self.gain_a, self.gain_b
        a4, a3, a2, a1, a0 = h * tau, h + tau, 1 + kd * h, kd + kp * h, kp
        return a3 * a2 > a4 * a1 and a3 * a2 * a1 > a4 * a1 * a1 + a3 * a3 * a0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _uniform(rng: np.random.Generator, lo_hi: tuple[float, float]) -> float:
    return round(float(rng.uniform(*lo_hi)), 3)


def draw(rng: np.random.Generator, kind: str | None = None) -> Scenario:
    """A random internally stable :class:`Scenario` (``kind``: ``ploeg``, ``acc`` or
    either)."""
    while True:
        out = _draw_one(rng, kind)
        if out.stable():
            return out


def _draw_one(rng: np.random.Generator, kind: str | None) -> Scenario:
    k = kind or str(rng.choice(KINDS))
    at_rest = bool(rng.random() < 0.5)
    profile = str(rng.choice(PROFILES))
    accel = _uniform(rng, ACCEL)
    if not at_rest and profile != "brake" and rng.random() < 0.5:
        accel = -accel
    return Scenario(
        kind=k,
        vehicles=int(rng.integers(VEHICLES[0], VEHICLES[1] + 1)),
        tau=_uniform(rng, TAU),
        headway=_uniform(rng, HEADWAY),
        gain_a=_uniform(rng, PLOEG_KP if k == "ploeg" else ACC_LAMBDA),
        gain_b=_uniform(rng, PLOEG_KD),
        delay_steps=int(rng.integers(DELAY_STEPS[0], DELAY_STEPS[1] + 1)),
        speed=0.0 if at_rest else _uniform(rng, SPEED),
        profile=profile,
        accel=accel,
        start=_uniform(rng, START),
    )
