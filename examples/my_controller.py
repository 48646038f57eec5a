"""A user-defined controller, loaded by ``kind = "my_controller.py:MyController"``.

platoonlab imports this file (relative to the config's folder), validates the gains of
``[controller]`` with ``Params`` and calls ``law`` inside its compiled engine, and the
runtime calls the same function at 10 Hz: no change to platoonlab is needed. ``linearize``
(optional) gives ``platoonlab analyze`` and ``map`` the law's linear form, so that they can
decide its exact internal and string stability.

This one is a predecessor-following CACC with a feed-forward of the predecessor's
broadcast command (Naus et al., "String-stable CACC design and experimental validation",
IEEE T-VT 59(9), 2010, in its simplest static form)::

    u_i = kp (gap - h v_i - d) + kd (v_{i-1} - v_i) + kff u_{i-1}

with ``v_{i-1}`` and ``u_{i-1}`` as received (the range sensor's rate and 0 when unknown).
"""

# Every law and pack() share one signature; this one does not read all of it.
# ruff: noqa: ARG001, ARG003

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict, Field

from platoonlab.control import Linearization


class MyGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)

    kp: float = Field(default=0.2, gt=0, description="spacing-error gain [1/s^2]")
    kd: float = Field(default=0.7, ge=0, description="relative-speed gain [1/s]")
    kff: float = Field(default=0.5, ge=0, le=1, description="command feed-forward [-]")


# No cache=True: platoonlab imports this file under a generated module name, which a
# cached copy could not find again in the next process. Compiling it takes a fraction of
# a second; the engine itself stays cached.
@njit
def my_law(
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
    j = i - 1
    rel_speed = v[j] - v[i] if known[j] else gap_rate
    feed = u[j] if known[j] else 0.0
    e = gap - (headway[i] * v[i] + standstill[i])
    return float(params[0] * e + params[1] * rel_speed + params[2] * feed)


class MyController:
    kind: ClassVar[str] = "my_controller"
    Params: ClassVar[type[MyGains]] = MyGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = my_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> Any:
        g = MyGains.model_validate(gains.model_dump())
        return np.array([g.kp, g.kd, g.kff], dtype=np.float64)

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization:
        # The law is linear, so its linearisation is exact: the coefficient of every input
        # it reads, with the predecessor received (G: the gap, V: speeds, U: commands).
        #   U_i = kp (G - h V_i) + kd (V_{i-1} - V_i) + kff U_{i-1}
        g = MyGains.model_validate(gains.model_dump())
        i, h = vehicle.index, vehicle.headway
        return Linearization.of(
            gap=g.kp,
            v={i: -g.kp * h - g.kd, i - 1: g.kd},
            u={i - 1: g.kff},
        )
