"""A controller's linearisation: its law about steady cruising, in the Laplace domain.

The exact analysis (:mod:`platoonlab.analysis.interconnection`) needs each follower's law
as a linear relation between Laplace transforms. A controller class offers it with the
classmethod ``linearize(gains, vehicle, config) -> Linearization`` (the arguments of
``pack``). The relation is written on the law's own inputs, the view of
:mod:`platoonlab.control.base`::

    den(s) U_i = Σ_j [ p_j(s) P_j + v_j(s) V_j + a_j(s) A_j + u_j(s) U_j ] + g(s) G + r(s) R

``P_j, V_j, A_j, U_j`` are vehicle ``j``'s position, speed, acceleration and broadcast
command as the law of ``i`` sees them (``j = i``: its own), ``G`` and ``R`` the range
sensor's gap and gap rate, and every coefficient a polynomial in ``s`` given by its
coefficients in ascending powers (``(c0, c1)`` is ``c0 + c1 s``; a number is a constant).
Constant terms (standstill gap, lengths) only shift the equilibrium and drop out.

- A static law (``memory = 0``) has ``den = 1`` and constant coefficients: its partial
  derivatives with respect to its inputs, exact when the law is linear.
- A law with internal state gives the transfer function of its continuous-time limit
  (``dt -> 0``) with the state eliminated: Ploeg's ``h u' = -u + kp e + kd e' + u_{i-1}``
  is ``den = 1 + h s``.

The analysis closes the loop with every vehicle's lag ``(tau_j s^3 + s^2) P_j = U_j``
(eq. ``vehicel_model``), ``V = s P``, ``A = s^2 P``, ``G = P_{i-1} - P_i``, and delays the
inputs as the simulator does: a neighbour's entries arrive Δ late, the own ``p, v, a`` are
Δ late when ``controller.delay_own_state``, the own ``u`` and the range sensor are not.
The linearisation assumes nominal operation: every neighbour received, no limit active.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

Poly = tuple[float, ...]
"""Polynomial coefficients in ascending powers of s."""

Coef = float | Sequence[float]
"""A coefficient as a user writes it: a number or ascending polynomial coefficients."""

SIGNALS = ("p", "v", "a", "u")
"""The view entries of a vehicle a law reads: position, speed, acceleration, command."""


def poly(c: Coef) -> Poly:
    """``c`` as ascending coefficients with trailing zeros removed (``()`` is zero)."""
    out = [float(c)] if isinstance(c, int | float) else [float(x) for x in c]
    while out and out[-1] == 0.0:
        out.pop()
    return tuple(out)


def _entries(m: Mapping[int, Coef] | None) -> dict[int, Poly]:
    out = {}
    for j, c in (m or {}).items():
        pc = poly(c)
        if pc:
            out[int(j)] = pc
    return out


@dataclass(frozen=True)
class Linearization:
    """``den(s) U_i = Σ_j [p_j P_j + v_j V_j + a_j A_j + u_j U_j] + gap G + gap_rate R``.

    ``p, v, a, u`` map a vehicle index ``j`` (``i`` itself or a neighbour of ``i``) to its
    coefficient polynomial; build one with :meth:`of`, which accepts plain numbers.
    """

    p: Mapping[int, Poly] = field(default_factory=dict)
    v: Mapping[int, Poly] = field(default_factory=dict)
    a: Mapping[int, Poly] = field(default_factory=dict)
    u: Mapping[int, Poly] = field(default_factory=dict)
    gap: Poly = ()
    gap_rate: Poly = ()
    den: Poly = (1.0,)

    @classmethod
    def of(
        cls,
        *,
        p: Mapping[int, Coef] | None = None,
        v: Mapping[int, Coef] | None = None,
        a: Mapping[int, Coef] | None = None,
        u: Mapping[int, Coef] | None = None,
        gap: Coef = 0.0,
        gap_rate: Coef = 0.0,
        den: Coef = 1.0,
    ) -> Linearization:
        """A linearisation from numbers or coefficient sequences (zeros dropped)."""
        d = poly(den)
        if not d:
            raise ValueError("linearisation: den(s) must not be zero")
        return cls(
            p=_entries(p),
            v=_entries(v),
            a=_entries(a),
            u=_entries(u),
            gap=poly(gap),
            gap_rate=poly(gap_rate),
            den=d,
        )

    def signal(self, name: str) -> Mapping[int, Poly]:
        """The coefficients of one view signal (``"p"``, ``"v"``, ``"a"`` or ``"u"``)."""
        out: Mapping[int, Poly] = getattr(self, name)
        return out

    def vehicles(self) -> set[int]:
        """Every vehicle whose entries the law reads."""
        return {j for name in SIGNALS for j in self.signal(name)}


class Accumulator:
    """Collects the coefficients of a static law term by term (``add("v", j, c)``)."""

    def __init__(self) -> None:
        self._terms: dict[str, dict[int, float]] = {name: {} for name in SIGNALS}

    def add(self, signal: str, j: int, coef: float) -> None:
        """Add ``coef`` to the coefficient of vehicle ``j``'s ``signal``."""
        row = self._terms[signal]
        row[j] = row.get(j, 0.0) + coef

    def build(self, gap: Coef = 0.0, gap_rate: Coef = 0.0, den: Coef = 1.0) -> Linearization:
        """The :class:`Linearization` of the terms added, with the sensor terms given."""
        t = self._terms
        return Linearization.of(
            p=t["p"], v=t["v"], a=t["a"], u=t["u"], gap=gap, gap_rate=gap_rate, den=den
        )
