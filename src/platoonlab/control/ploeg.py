"""The CACC of Ploeg, Scheepers, van Nunen, van de Wouw & Nijmeijer, "Design and
experimental evaluation of cooperative adaptive cruise control", IEEE ITSC 2011, eq. (9)::

    h u_i' = -u_i + kp e_i + kd e_i' + u_{i-1}

Signals, as in the paper (sec. III): the spacing error ``e_i = gap - (h v_i + d)`` and its
rate ``e_i' = gap_rate - h a_i`` come from the vehicle's own sensors, the range sensor
(radar: ``gap`` and ``gap_rate = v_{i-1} - v_i``) and its own speed and acceleration; the
only communicated signal is the predecessor's command ``u_{i-1}`` (the view's ``u[i-1]``,
delayed by the channel; 0 when nothing was received). The predecessor's received speed is
not used, so a communication delay acts on the feed-forward ``u_{i-1}`` only.

The controller's state is ``u_i`` itself (``memory = 1``), integrated with forward Euler
over the law's period ``dt``: ``u_i <- u_i + dt/h (-u_i + kp e_i + kd e_i' + u_{i-1})``.
Needs ``h > 0``.

Plexe's PLOEG (SUMO ``MSCFModel_CC::_ploeg``, checked against its source) reads the same
signals: SUMO's leader gap and the leader's speed (its radar; the communicated speed is not
used), the own speed and ``getAcceleration()``, and the communicated ``u_{i-1}``
(``ccpsa``'s controller acceleration with ``ccca = 1``), with the same forward-Euler step
of one SUMO step. One deliberate difference remains: Plexe integrates from the command
SUMO finally realised (after its ``ccumin``/``ccumax`` clamp and the ``v >= 0`` clip, so a
vehicle at rest restarts its state from 0), while this law integrates its own state (the
law does not know the low-level limits applied after it). The two agree while no limit is
active and no vehicle is held at rest.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import BaseModel

from platoonlab.control.base import FloatArray
from platoonlab.control.linearization import Linearization
from platoonlab.control.params import PloegGains
from platoonlab.control.registry import register
from platoonlab.errors import ConfigError
from platoonlab.jit import njit


@njit(cache=True)
def ploeg_law(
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
    kd = params[1]
    h = params[2]
    j = i - 1
    u_pred = u[j] if known[j] else 0.0  # the only communicated signal
    e = gap - (h * v[i] + standstill[i])  # range sensor and own speed
    e_rate = gap_rate - h * a[i]  # range-rate sensor and own acceleration
    mem[0] += dt / h * (-mem[0] + kp * e + kd * e_rate + u_pred)
    return float(mem[0])


@register
class PloegController:
    """Ploeg's CACC: ``params = [kp, kd, h]``, internal state ``u_i``; radar and own
    sensors, only ``u_{i-1}`` communicated."""

    kind: ClassVar[str] = "ploeg"
    Params: ClassVar[type[PloegGains]] = PloegGains
    memory: ClassVar[int] = 1
    law: ClassVar[Any] = ploeg_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> FloatArray:
        assert isinstance(gains, PloegGains)
        if vehicle.index > 0 and vehicle.headway <= 0:
            raise ConfigError(
                f"spacing.headway: controller 'ploeg' needs h > 0 (vehicle {vehicle.index}),"
                f" got {vehicle.headway}"
            )
        return np.array([gains.kp, gains.kd, vehicle.headway], dtype=np.float64)

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization:
        """Exact in the limit dt -> 0 (the law integrates its state with forward Euler):
        ``(1 + h s) U_i = kp (G - h V_i) + kd (R - h A_i) + U_{i-1}``, with the range
        sensor's gap ``G`` and gap rate ``R`` and the received command ``U_{i-1}``."""
        assert isinstance(gains, PloegGains)
        cls.pack(gains, vehicle, config)  # the same h > 0 check
        i, h = vehicle.index, vehicle.headway
        return Linearization.of(
            v={i: -gains.kp * h},
            a={i: -gains.kd * h},
            u={i - 1: 1.0},
            gap=gains.kp,
            gap_rate=gains.kd,
            den=(1.0, h),
        )
