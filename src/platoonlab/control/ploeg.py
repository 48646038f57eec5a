"""The CACC of Ploeg, Scheepers, van Nunen, van de Wouw & Nijmeijer, "Design and
experimental evaluation of cooperative adaptive cruise control", IEEE ITSC 2011, eq. (9)::

    u_i' = (1/h) ( -u_i + kp e_i + kd e_i' + u_{i-1} )

with the spacing error ``e_i = gap - (h v_i + d)``, its rate
``e_i' = v_{i-1} - v_i - h a_i`` (``v_{i-1}`` as received from the predecessor, the range
sensor's ``gap_rate`` when nothing was received) and ``u_{i-1}`` the command the predecessor
broadcast (0 when unknown). The controller's state is ``u_i`` itself (``memory = 1``),
integrated here with forward Euler over the law's period ``dt``. Needs ``h > 0``.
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
    v_pred = v[j] if known[j] else v[i] + gap_rate
    u_pred = u[j] if known[j] else 0.0
    e = gap - (h * v[i] + standstill[i])
    e_rate = v_pred - v[i] - h * a[i]
    mem[0] += dt / h * (-mem[0] + kp * e + kd * e_rate + u_pred)
    return float(mem[0])


@register
class PloegController:
    """Ploeg's CACC: ``params = [kp, kd, h]``, internal state ``u_i``."""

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
        ``(1 + h s) U_i = kp (G - h V_i) + kd (V_{i-1} - V_i - h A_i) + U_{i-1}``."""
        assert isinstance(gains, PloegGains)
        cls.pack(gains, vehicle, config)  # the same h > 0 check
        i, h = vehicle.index, vehicle.headway
        return Linearization.of(
            v={i: -gains.kp * h - gains.kd, i - 1: gains.kd},
            a={i: -gains.kd * h},
            u={i - 1: 1.0},
            gap=gains.kp,
            den=(1.0, h),
        )
