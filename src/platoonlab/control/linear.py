"""The paper's linear multiple-predecessor law (eq. ``control_input_with_uniform_delay``).

For every neighbour ``j`` of vehicle ``i`` (any topology, ahead or behind)::

    u_i = - Σ_j [ kp (p_i - p_j - δ_ij) + kv (v_i - v_j) + ka (a_i - a_j) ]

with ``δ_ij`` the desired value of ``p_i - p_j`` under the constant-time-headway policy
(eq. ``desired_distance``): for ``j < i``
``δ_ij = -[Σ_{k=j+1..i} (h_k v_k + d_k) + Σ_{m=j..i-1} length_m]``, and for ``j > i``
``δ_ij = +[Σ_{k=i+1..j} (h_k v_k + d_k) + Σ_{m=i..j-1} length_m]``. A speed ``v_k`` of an
intermediate vehicle that ``i`` does not receive is replaced by ``v_i`` (for the paper's MPF
every intermediate is received, so this is exactly its law).

Sign: the paper's general formula prints ``+`` in front of the sum, its experiment
equations (``mpf_controller_vehicle1``, ``mpf_controller_vehicle2``) print ``-``; only the
``-`` makes a vehicle that is too close brake, and it is the one used here.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from platoonlab.control.base import FloatArray
from platoonlab.control.linearization import Accumulator, Linearization
from platoonlab.control.params import LinearGains
from platoonlab.control.registry import register
from platoonlab.jit import njit


@njit(cache=True, inline="always")
def _speed_seen(k: int, i: int, v: Any, known: Any) -> float:
    return float(v[k]) if known[k] else float(v[i])


@njit(cache=True, inline="always")
def linear_law(
    i: int,
    nbrs: Any,
    p: Any,
    v: Any,
    a: Any,
    u: Any,
    known: Any,
    gap: float,
    gap_rate: float,
    headway: Any,
    standstill: Any,
    length: Any,
    params: Any,
    mem: Any,
    dt: float,
) -> float:
    kp = params[0]
    kv = params[1]
    ka = params[2]
    total = 0.0
    for j in nbrs:
        if not known[j]:
            continue
        if j < i:
            desired = 0.0
            for k in range(j + 1, i + 1):
                desired += headway[k] * _speed_seen(k, i, v, known) + standstill[k]
            for m in range(j, i):
                desired += length[m]
            pos_err = p[i] - p[j] + desired
        else:
            desired = 0.0
            for k in range(i + 1, j + 1):
                desired += headway[k] * _speed_seen(k, i, v, known) + standstill[k]
            for m in range(i, j):
                desired += length[m]
            pos_err = p[i] - p[j] - desired
        total += kp * pos_err + kv * (v[i] - v[j]) + ka * (a[i] - a[j])
    return -total


@register
class LinearController:
    """The paper's law for any neighbour set; gains ``kp, kv, ka`` per vehicle."""

    kind: ClassVar[str] = "linear"
    Params: ClassVar[type[LinearGains]] = LinearGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = linear_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> FloatArray:
        assert isinstance(gains, LinearGains)
        return np.array([gains.kp, gains.kv, gains.ka], dtype=np.float64)

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization:
        """Exact (the law is linear): the partial derivatives of :func:`linear_law` with
        every neighbour received; an intermediate speed ``v_k`` not received counts on
        ``v_i``, as in the law."""
        assert isinstance(gains, LinearGains)
        i = vehicle.index
        nbrs = set(config.topology.neighbors[i])
        acc = Accumulator()
        for j in sorted(nbrs):
            for signal, k in (("p", gains.kp), ("v", gains.kv), ("a", gains.ka)):
                acc.add(signal, i, -k)
                acc.add(signal, j, k)
            # u = -kp (p_i - p_j + sigma Σ_k h_k v_k): sigma = +1 ahead (k = j+1..i), -1 behind
            sigma, ks = (1.0, range(j + 1, i + 1)) if j < i else (-1.0, range(i + 1, j + 1))
            for k in ks:
                seen = k if k in nbrs else i
                acc.add("v", seen, -sigma * gains.kp * config.vehicles[k].headway)
        return acc.build()
