"""Adaptive cruise control on the vehicle's own sensors (also the CACC fallback).

The constant-time-headway ACC of Rajamani, *Vehicle Dynamics and Control* (2nd ed., 2012),
§5.3, as used for degraded CACC by Ploeg et al., "Graceful degradation of cooperative
adaptive cruise control", IEEE T-ITS 16(1), 2015::

    u_i = kp (gap - h v_i - d) + kv (v_{i-1} - v_i),     v_{i-1} - v_i = gap_rate

on the range sensor (``gap``, ``gap_rate``) and the own speed only: no communication.
``h`` is ``AccGains.headway`` (default: the vehicle's ``spacing.headway``), ``d`` the
vehicle's standstill gap.

Plexe's ACC (SUMO ``MSCFModel_CC::_acc``, Rajamani eq. 6.18, checked against its source)
reads the same signals, SUMO's leader gap and the leader's speed (its radar) and the own
speed: ``u = -(1/h) (v_i - v_{i-1} + λ (h v_i + 2 - gap))``, which is this law with
``kp = λ/h``, ``kv = 1/h`` and ``d = 2`` m. Deliberate differences: Plexe hands over to
its cruise control when the gap exceeds 250 m (its radar range) or when the cruise
control asks for less, and it records the command SUMO realised (0 for a vehicle held at
rest); this law has no cruise mode.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from platoonlab.control.base import FloatArray
from platoonlab.control.linearization import Linearization
from platoonlab.control.params import AccGains
from platoonlab.control.registry import register
from platoonlab.jit import njit


@njit(cache=True)
def acc_law(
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
    h = params[2]
    return float(kp * (gap - h * v[i] - standstill[i]) + kv * gap_rate)


@register
class AccController:
    """ACC: ``params = [kp, kv, h]``; needs only the range sensor and the own speed."""

    kind: ClassVar[str] = "acc"
    Params: ClassVar[type[AccGains]] = AccGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = acc_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> FloatArray:
        assert isinstance(gains, AccGains)
        h = vehicle.headway if gains.headway is None else gains.headway
        return np.array([gains.kp, gains.kv, h], dtype=np.float64)

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization:
        """Exact (the law is linear): ``U_i = kp (G - h V_i) + kv R``, sensors only."""
        assert isinstance(gains, AccGains)
        h = vehicle.headway if gains.headway is None else gains.headway
        return Linearization.of(v={vehicle.index: -gains.kp * h}, gap=gains.kp, gap_rate=gains.kv)
