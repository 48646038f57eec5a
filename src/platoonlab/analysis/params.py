"""The parameters of one vehicle's loop, as the closed-form analysis sees them.

A :class:`LoopParams` gathers what eqs. ``internal_stability_conditions``,
``transfer_function_H``, ``string_stability_conditions`` and ``hmin_criteria`` need for one
vehicle ``i``: its own lag, gains and headway, the uniform delay and ``r_i``, the number of
predecessors it listens to. Only the linear law (``controller.kind = "linear"``) is analysed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from platoonlab.config import Config
from platoonlab.control.params import LinearGains
from platoonlab.errors import AnalysisError


@dataclass(frozen=True)
class LoopParams:
    """One vehicle's loop: ``tau s^3 + s^2 + r e^{-Δs} (ka s^2 + (kv + kp h) s + kp)``."""

    tau: float  # powertrain lag [s]
    kp: float  # position gain [1/s^2]
    kv: float  # speed gain [1/s]
    ka: float  # acceleration gain [-]
    h: float  # time headway [s]
    delay: float  # uniform communication delay Δ [s]
    r: int  # predecessors listened to, r_i [-]
    delay_own_state: bool = True  # own p, v, a also delayed by Δ

    def as_kwargs(self) -> dict[str, Any]:
        """The fields as keyword arguments of the closed forms (``h_l``, ``loop_stability``)."""
        return asdict(self)

    @property
    def c(self) -> float:
        """The speed coefficient of the loop, ``kv + kp h`` [1/s]."""
        return self.kv + self.kp * self.h


def require_linear(config: Config) -> None:
    """Raise :class:`AnalysisError` unless the config uses the paper's linear law."""
    kind = config.controller.kind
    if kind != "linear":
        raise AnalysisError(
            f"controller.kind: the stability analysis covers the paper's linear law only,"
            f" got {kind!r}"
        )


def is_mpf_vehicle(config: Config, i: int) -> bool:
    """True when vehicle ``i`` listens exactly to ``i-1, ..., i-r_i`` (the paper's MPF)."""
    nbrs = set(config.topology.neighbors[i])
    return i >= 1 and nbrs == set(range(i - len(nbrs), i))


def loop_params(config: Config, i: int) -> LoopParams:
    """The closed-form loop of follower ``i`` with its own ``r_i``, tau, h and gains."""
    require_linear(config)
    if not 1 <= i < config.n:
        raise AnalysisError(f"vehicle {i}: not a follower (1..{config.n - 1})")
    veh = config.vehicles[i]
    gains = veh.gains
    if not isinstance(gains, LinearGains):
        raise AnalysisError(f"vehicles[{i}]: gains are not the linear law's (kp, kv, ka)")
    return LoopParams(
        tau=veh.tau,
        kp=gains.kp,
        kv=gains.kv,
        ka=gains.ka,
        h=veh.headway,
        delay=config.delay,
        r=len(config.topology.predecessors(i)),
        delay_own_state=config.controller.delay_own_state,
    )
