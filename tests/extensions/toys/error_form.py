"""The paper's MPF law written in spacing-error form, from outside platoonlab.

For every predecessor ``j`` of follower ``i`` the law forms the spacing error to it and
adds the PD-plus-acceleration terms::

    e_ij = p_j - p_i - Σ_{k=j+1..i} (h_k v_k + d_k) - Σ_{m=j..i-1} length_m
    u_i  = Σ_j [ kp e_ij + kv (v_j - v_i) + ka (a_j - a_i) ]

It is the paper's eq. ``control_input_with_uniform_delay`` for predecessor-only
topologies, written differently (no sign flip, no desired-distance variable); its
``linearize`` is derived from this form by hand, not from the built-in one.
``Opaque`` is a controller that offers no linearisation.
"""

# Every law and pack() share one signature; these do not read all of it.
# ruff: noqa: ARG003

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from platoonlab.control import Linearization


class ErrorGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    kp: float = Field(gt=0)
    kv: float = Field(ge=0)
    ka: float = Field(ge=0)


@njit
def error_law(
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
    total = 0.0
    for j in nbrs:
        if not known[j] or j > i:
            continue
        e = p[j] - p[i]
        for k in range(j + 1, i + 1):
            e -= headway[k] * v[k] + standstill[k]
        for m in range(j, i):
            e -= length[m]
        total += params[0] * e + params[1] * (v[j] - v[i]) + params[2] * (a[j] - a[i])
    return total


class ErrorForm:
    kind: ClassVar[str] = "error_form"
    Params: ClassVar[type[ErrorGains]] = ErrorGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = error_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> Any:
        g = ErrorGains.model_validate(gains.model_dump())
        return np.array([g.kp, g.kv, g.ka], dtype=np.float64)

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization:
        g = ErrorGains.model_validate(gains.model_dump())
        i = vehicle.index
        p: dict[int, float] = {}
        v: dict[int, float] = {}
        a: dict[int, float] = {}
        for j in config.topology.predecessors(i):
            p[j] = p.get(j, 0.0) + g.kp
            p[i] = p.get(i, 0.0) - g.kp
            for k in range(j + 1, i + 1):  # the speeds in e_ij
                v[k] = v.get(k, 0.0) - g.kp * config.vehicles[k].headway
            v[j] = v.get(j, 0.0) + g.kv
            v[i] = v.get(i, 0.0) - g.kv
            a[j] = a.get(j, 0.0) + g.ka
            a[i] = a.get(i, 0.0) - g.ka
        return Linearization.of(p=p, v=v, a=a)


class Opaque:
    """The same law, without ``linearize``: it simulates, it cannot be analysed."""

    kind: ClassVar[str] = "opaque"
    Params: ClassVar[type[ErrorGains]] = ErrorGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = error_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> Any:
        return ErrorForm.pack(gains, vehicle, config)
