"""Plausibility of what a vehicle receives: every beacon state is checked before use.

:class:`StateCheck` holds the bounds of one sender, from its ``[vehicle]`` values and the
platform's physical bounds below, and the sender's last accepted state. A state
(``t, p, v, a, u, gap``) passes when

* ``t, p, v, a, u`` are finite and ``gap`` is finite or NaN (no range reading);
* ``0 <= t <= now + future`` (platform time; ``future`` covers the clock offsets that the
  replay window tolerates, :data:`~.replay.FRESHNESS`, scaled by ``time_scale``);
* ``|p| <= MAX_POSITION``, ``v`` within ``[v_min, v_max]`` (``max_speed``, else
  :data:`MAX_SPEED`; no reverse unless ``allow_reverse``), ``|a|, |u| <= a_max`` (the
  sender's acceleration limits, brake and e-stop decelerations, else :data:`MAX_ACCEL`,
  plus :data:`ACCEL_MARGIN` for sensor noise);
* against the sender's last accepted state, when that is at most :data:`JUMP_HORIZON`
  old: ``|p - p_last| <= v_max |dt| + POSITION_MARGIN`` and
  ``|v - v_last| <= a_max |dt| + SPEED_MARGIN``.

The reference state ages out after :data:`JUMP_HORIZON`, so a sender whose states were
refused (a restart, a reset) is accepted again on its own absolute bounds: no state it sent
can make its receivers refuse it forever. Pure code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from platoonlab.config import Config
from platoonlab.runtime.replay import FRESHNESS

MAX_SPEED = 100.0
"""Speed bound of a sender without ``vehicle.max_speed`` [m/s] (360 km/h)."""
MAX_ACCEL = 9.81
"""Acceleration bound of a sender without ``vehicle.accel_limits`` [m/s^2] (1 g: more than
tyres transmit on a road)."""
ACCEL_MARGIN = 2.0
"""Allowance for IMU noise and fusion overshoot on top of the acceleration bound [m/s^2]."""
MAX_POSITION = 1e7
"""Position bound [m] (10 000 km of travel)."""
POSITION_MARGIN = 1.0
"""Position jump allowed at dt = 0 (estimate corrections, noise) [m]."""
SPEED_MARGIN = 1.0
"""Speed jump allowed at dt = 0 [m/s]."""
JUMP_HORIZON = 2.0
"""Age after which the last accepted state is no reference any more [s, platform time]."""


@dataclass(frozen=True)
class State:
    """One received state (platform time ``t`` [s], SI)."""

    t: float
    p: float
    v: float
    a: float
    u: float
    gap: float = math.nan


@dataclass(frozen=True)
class Bounds:
    """Physical bounds of one sender."""

    v_min: float  # [m/s]
    v_max: float  # [m/s]
    a_max: float  # [m/s^2]
    future: float  # [s, platform time]

    @classmethod
    def of(cls, config: Config, sender: int) -> Bounds:
        veh = config.vehicles[sender]
        rt = config.runtime
        v_max = veh.max_speed if veh.max_speed is not None else MAX_SPEED
        limits = veh.accel_limits
        a_max = max(abs(limits[0]), abs(limits[1])) if limits is not None else MAX_ACCEL
        a_max = max(a_max, rt.brake_decel, rt.estop_decel) + ACCEL_MARGIN
        v_min = -v_max if veh.allow_reverse else -SPEED_MARGIN
        return cls(v_min, v_max + SPEED_MARGIN, a_max, FRESHNESS * rt.time_scale)


def problem(  # noqa: PLR0911 (one return per rule reads best)
    s: State, now: float, b: Bounds, last: State | None
) -> str | None:
    """Why ``s`` is implausible at receiver platform time ``now`` [s]; None when it is fine."""
    values = (s.t, s.p, s.v, s.a, s.u)
    if not all(math.isfinite(x) for x in values) or math.isinf(s.gap):
        return "non-finite value"
    if s.t < 0.0 or s.t > now + b.future:
        return f"time {s.t:.6g} s outside [0, {now + b.future:.6g}] s"
    if abs(s.p) > MAX_POSITION:
        return f"position {s.p:.6g} m beyond {MAX_POSITION:g} m"
    if not b.v_min <= s.v <= b.v_max:
        return f"speed {s.v:.6g} m/s outside [{b.v_min:g}, {b.v_max:g}] m/s"
    if abs(s.a) > b.a_max or abs(s.u) > b.a_max:
        return f"acceleration {max(abs(s.a), abs(s.u)):.6g} m/s^2 beyond {b.a_max:g} m/s^2"
    if last is not None and abs(s.t - last.t) <= JUMP_HORIZON:
        dt = abs(s.t - last.t)
        if abs(s.p - last.p) > b.v_max * dt + POSITION_MARGIN:
            return f"position jump {s.p - last.p:.6g} m in {dt:.3g} s"
        if abs(s.v - last.v) > b.a_max * dt + SPEED_MARGIN:
            return f"speed jump {s.v - last.v:.6g} m/s in {dt:.3g} s"
    return None


@dataclass
class StateCheck:
    """The bounds and last accepted state of one sender; counts what it refused."""

    bounds: Bounds
    last: State | None = None
    accepted: int = 0
    refused: int = 0
    reason: str = ""

    def __call__(self, s: State, now: float) -> bool:
        """True (and ``s`` becomes the reference) when ``s`` is plausible at ``now``."""
        why = problem(s, now, self.bounds, self.last)
        if why is not None:
            self.refused += 1
            self.reason = why
            return False
        self.accepted += 1
        self.last = s
        return True
