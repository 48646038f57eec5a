"""The paper's sufficient conditions: Theorem 1 (internal), Theorem 2 (string), h_min.

These are the conditions of Abolfazli et al. (2021) as summarised in the paper
(eqs. ``internal_stability_conditions``, ``internal_stability_specification``,
``string_stability_conditions``, ``hmin_criteria``), evaluated per vehicle with its own
``r_i``, tau_i, h_i and gains. They are *sufficient* conditions: a loop can violate them and
still be stable; the exact verdicts are in :mod:`platoonlab.analysis.margins` and
:mod:`platoonlab.analysis.interconnection`.

Theorem 1's fourth condition is printed with a stray parenthesis in the paper
(``k_v + k_p h ) >= k_p tau``); it is read as ``kv + kp h >= kp tau``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from platoonlab.analysis.params import LoopParams

_RELATIONS: dict[str, Callable[[float], bool]] = {
    "> 0": lambda x: x > 0,
    ">= 0": lambda x: x >= 0,
    "<= 0": lambda x: x <= 0,
    "!= 0": lambda x: x != 0,
    "< 1": lambda x: x < 1,
}
"""Each condition is ``value <relation>``; the relation names the rule."""


@dataclass(frozen=True)
class Condition:
    """One sufficient condition: its name, the value of its left side and whether it holds."""

    name: str  # e.g. "theorem2.6[l=2]"
    expression: str  # the left side, in the paper's symbols
    relation: str  # a key of _RELATIONS
    value: float
    equation: str  # the paper's equation label

    @property
    def holds(self) -> bool:
        return _RELATIONS[self.relation](self.value)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "expression": f"{self.expression} {self.relation}",
            "value": self.value,
            "holds": self.holds,
            "equation": self.equation,
        }


def theorem1(p: LoopParams) -> tuple[Condition, ...]:
    """Theorem 1's gain conditions (eq. ``internal_stability_conditions``)."""
    eq = "internal_stability_conditions"
    return (
        Condition("theorem1.1", "kp", "> 0", p.kp, eq),
        Condition("theorem1.2", "ka", "> 0", p.ka, eq),
        Condition(
            "theorem1.3",
            "kp - tau (kv + kp h) + tau^2 kp",
            "!= 0",
            p.kp - p.tau * p.c + p.tau**2 * p.kp,
            eq,
        ),
        # The paper prints "k_v + k_p h ) >= k_p tau": a stray parenthesis.
        Condition("theorem1.4", "kv + kp h - kp tau", ">= 0", p.c - p.kp * p.tau, eq),
    )


def delay_bound(p: LoopParams) -> Condition:
    """Theorem 1's delay bound (eq. ``internal_stability_specification``)."""
    return Condition(
        "theorem1.delay",
        "Δ r (kv + kp h)",
        "< 1",
        p.delay * p.r * p.c,
        "internal_stability_specification",
    )


def sufficient_delay(p: LoopParams) -> float:
    """The largest Δ Theorem 1 covers, ``1 / (r (kv + kp h))`` [s] (inf when kv + kp h = 0)."""
    denom = p.r * p.c
    return float("inf") if denom <= 0 else 1.0 / denom


def theorem2(p: LoopParams) -> tuple[Condition, ...]:
    """Theorem 2's conditions 1..6, the 6th for every l = 1..r.

    eq. ``string_stability_conditions``, with r = r_i of the vehicle.
    """
    eq = "string_stability_conditions"
    tau, kp, kv, ka, h, dl, r = p.tau, p.kp, p.kv, p.ka, p.h, p.delay, p.r
    out = [
        Condition("theorem2.1", "kv + kp (h - tau)", ">= 0", kv + kp * (h - tau), eq),
        Condition(
            "theorem2.2", "2 tau Δ - Δ h - tau h", "<= 0", 2 * tau * dl - dl * h - tau * h, eq
        ),
        Condition("theorem2.3", "ka - tau (kv + kp h)", "<= 0", ka - tau * p.c, eq),
        Condition("theorem2.4", "tau - 2 r ka Δ", ">= 0", tau - 2 * r * ka * dl, eq),
        Condition(
            "theorem2.5",
            "1 + 2 r (ka - tau (kv + kp h)) + 2 r Δ (kp (tau - h) - kv)",
            ">= 0",
            1 + 2 * r * (ka - tau * p.c) + 2 * r * dl * (kp * (tau - h) - kv),
            eq,
        ),
    ]
    for l in range(1, r + 1):  # noqa: E741 - the paper's index l
        value = (
            r**2 * kp**2 * h**2 * (1 - (r - l) ** 2)
            + 2 * r**2 * kp * kv * h * (1 + r - l)
            - 2 * r * kp
        )
        out.append(
            Condition(
                f"theorem2.6[l={l}]",
                "r^2 kp^2 h^2 (1 - (r-l)^2) + 2 r^2 kp kv h (1 + r - l) - 2 r kp",
                ">= 0",
                value,
                eq,
            )
        )
    return tuple(out)


def h_min(tau: float, ka: float, delay: float, r: int) -> float:
    """The smallest headway of Theorem 2's region, ``2 (tau + Δ) / (2 r ka + 1)`` [s].

    eq. ``hmin_criteria``; with ``ka = 0`` and ``r = 1`` it is Xiao, Darbha and Gao's
    ``2 (tau + Δ)`` (2008/2011).
    """
    return 2.0 * (tau + delay) / (2.0 * r * ka + 1.0)


def headway_condition(p: LoopParams) -> Condition:
    """``h - h_min >= 0`` (eq. ``hmin_criteria``)."""
    return Condition(
        "hmin",
        "h - 2 (tau + Δ) / (2 r ka + 1)",
        ">= 0",
        p.h - h_min(p.tau, p.ka, p.delay, p.r),
        "hmin_criteria",
    )


def all_conditions(p: LoopParams) -> tuple[Condition, ...]:
    """Theorem 1, its delay bound, Theorem 2 and the headway condition, in that order."""
    return (*theorem1(p), delay_bound(p), *theorem2(p), headway_condition(p))
