"""SUMO's ``CC`` car-following model (Plexe's cruise controllers), as the vehicles' actuator.

Checked against the installed SUMO (1.28, ``src/microsim/cfmodels/MSCFModel_CC.cpp`` and
``CC_Const.h``), which is the authority here:

* Per-vehicle parameters go through ``vehicle.setParameter(id, "carFollowModel.<key>", v)``
  with Plexe's short keys (``ccfa``, ``ccac``, ...). Without the ``carFollowModel.`` prefix
  the call silently stores a generic vehicle parameter and the model never sees it; a key the
  model does not know (``carFollowModel.tau``) is also accepted silently and changes nothing.
  Values with several fields are separated by ``:`` (Plexe's ``ParBuffer``), not spaces.
* The engine lag τ is the vType attribute ``tauEngine`` (or ``carFollowModel.cctau``), not
  ``tau`` (the driver's reaction time of SUMO's other models). Plexe's ACC and PLOEG laws
  hard-code a standstill gap of 2 m; the ACC gain λ is only a vType attribute (``lambda``).
* ``activeController`` codes: DRIVER 0, ACC 1, CACC 2, FAKED_CACC 3, PLOEG 4, CONSENSUS 5,
  FLATBED 6. DRIVER hands the vehicle to a Krauss driver, so even a vehicle driven by a
  fixed acceleration (``ccfa = "1:u"``) needs a non-DRIVER controller active.
* Actuation (``FirstOrderLagModel``): the controller's acceleration ``u`` goes through
  ``a_{k+1} = α u + (1 - α) a_k`` with ``α = dt / (τ + dt)`` (backward Euler of
  ``τ a' + a = u``, eq. ``vehicel_model``), clipped to the vType's ``accel``/``decel``;
  then ``v_{k+1} = max(0, v_k + a_{k+1} dt)`` and SUMO's position update. A vehicle at rest
  commanded ``0 < u < 0.1`` m/s^2 (dt = 0.01 s) is taken to SUMO's smallest moving speed of
  1 mm/s, so SUMO realises more than the command in its first steps.
* What Plexe's laws read (``_v``, ``_ploeg``, ``_acc``): the radar's gap and the leader's
  speed from SUMO, the own speed and ``getAcceleration()``, and for PLOEG the predecessor's
  controller acceleration of the last ``ccpsa`` record (``ccca = 1``; its speed is not
  used). A ``ccsa`` record carries the command SUMO realised (after ``ccumin``/``ccumax``
  and the ``v >= 0`` clip) with 6 significant digits.
"""

from __future__ import annotations

import math
from types import ModuleType
from typing import Any

from platoonlab.config import VehicleParams

# Plexe parameter keys (CC_Const.h).
FIXED_ACCELERATION = "ccfa"
ACTIVE_CONTROLLER = "ccac"
DESIRED_SPEED = "ccds"
ENGINE_TAU = "cctau"
U_MIN = "ccumin"
U_MAX = "ccumax"
PLOEG_H = "ccph"
PLOEG_KP = "ccpkp"
PLOEG_KD = "ccpkd"
ACC_HEADWAY = "ccaht"
USE_CONTROLLER_ACCELERATION = "ccca"
PRECEDING_DATA = "ccpsa"
SPEED_AND_ACCELERATION = "ccsa"

PREFIX = "carFollowModel."

CONTROLLERS = {"driver": 0, "acc": 1, "cacc": 2, "faked-cacc": 3, "ploeg": 4, "consensus": 5}
"""Plexe's ``activeController`` codes by name."""

PLEXE_STANDSTILL = 2.0
"""The standstill gap Plexe's ACC and PLOEG laws hard-code [m] (``MSCFModel_CC::_acc``,
``_ploeg``)."""

TOP_SPEED = 100.0  # default top speed of a vehicle without vehicle.max_speed [m/s]
MIN_LENGTH = 0.01  # shortest vehicle SUMO accepts here [m]
LIMIT = 20.0  # default |accel| bound of SUMO's engine model without accel_limits [m/s^2]


def vtype(
    type_id: str, vehicle: VehicleParams, lanes: int, extra: dict[str, float]
) -> dict[str, str]:
    """Attributes of the ``<vType>`` of platoon vehicle ``vehicle``: CC model, its lag and
    length, no minimum gap (our gap is bumper to bumper), no speed deviation; ``extra``
    are further CC attributes (``ploegH``, ``lambda``, ...)."""
    lo, hi = vehicle.accel_limits or (-LIMIT, LIMIT)
    attrs = {
        "id": type_id,
        "carFollowModel": "CC",
        "tauEngine": repr(vehicle.tau),
        "length": repr(sumo_length(vehicle)),
        "minGap": "0",
        "accel": repr(hi if math.isfinite(hi) else LIMIT),
        "decel": repr(-lo if math.isfinite(lo) else LIMIT),
        "emergencyDecel": repr(max(-lo if math.isfinite(lo) else LIMIT, LIMIT)),
        "maxSpeed": repr(vehicle.max_speed or TOP_SPEED),
        "speedFactor": "1",
        "speedDev": "0",
        "lanesCount": str(lanes),
        "ccAccel": repr(LIMIT),
        "ccDecel": repr(LIMIT),
    }
    attrs.update({k: repr(float(v)) for k, v in extra.items()})
    return attrs


def sumo_length(vehicle: VehicleParams) -> float:
    """The vehicle's length in SUMO [m]: SUMO needs > 0, a length-0 vehicle gets 1 cm."""
    return max(vehicle.length, MIN_LENGTH)


def set_param(ls: ModuleType, vid: str, key: str, *values: Any) -> None:
    """``carFollowModel.<key>`` of vehicle ``vid`` to ``values`` joined by ``:``."""
    ls.vehicle.setParameter(vid, PREFIX + key, ":".join(_fmt(v) for v in values))


def get_param(ls: ModuleType, vid: str, key: str) -> list[float]:
    """The ``:``-separated fields of ``carFollowModel.<key>`` as floats."""
    text: str = ls.vehicle.getParameter(vid, PREFIX + key)
    return [float(x) for x in text.split(":") if x]


def set_fixed_acceleration(ls: ModuleType, vid: str, u: float) -> None:
    """Drive ``vid`` by the commanded acceleration ``u`` [m/s^2] through the CC engine lag."""
    ls.vehicle.setParameter(vid, PREFIX + FIXED_ACCELERATION, f"1:{u!r}")


def arm(ls: ModuleType, vid: str, vehicle: VehicleParams, controller: str = "acc") -> None:
    """Prepare a platoon vehicle after insertion: the Plexe controller ``controller`` active
    (overridden by a fixed acceleration when one is set), its lag, the command bounds, a
    desired speed that never caps it, and SUMO's safety checks and lane changes off (our
    controller, not SUMO's, is in charge)."""
    lo, hi = vehicle.accel_limits or (-LIMIT, LIMIT)
    set_param(ls, vid, ENGINE_TAU, vehicle.tau)
    set_param(ls, vid, U_MIN, lo)
    set_param(ls, vid, U_MAX, hi)
    set_param(ls, vid, DESIRED_SPEED, vehicle.max_speed or TOP_SPEED)
    set_param(ls, vid, ACTIVE_CONTROLLER, CONTROLLERS[controller])
    ls.vehicle.setSpeedMode(vid, 0)
    ls.vehicle.setLaneChangeMode(vid, 0)


RECORD_U = 2
"""Index of the controller acceleration in a ``ccsa`` record (speed, acceleration, u, x, y,
time, vx, vy, angle)."""


def vehicle_record(ls: ModuleType, vid: str) -> list[str]:
    """``vid``'s ``ccsa`` record as SUMO formats it (9 fields: speed, acceleration,
    controller acceleration, x, y, time, vx, vy, angle)."""
    text: str = ls.vehicle.getParameter(vid, PREFIX + SPEED_AND_ACCELERATION)
    return text.split(":")


def sumo_number(x: float) -> str:
    """``x`` as SUMO writes a parameter value (6 significant digits, ``ParBuffer``)."""
    return f"{x:.6g}"


def cruise_record(speed: float) -> list[str]:
    """A ``ccsa`` record of a vehicle cruising at ``speed`` [m/s] with zero acceleration
    and command (what our channel holds before the start)."""
    return [_fmt(speed), "0", "0", "0", "0", "0", _fmt(speed), "0", "0"]


def feed_preceding(ls: ModuleType, vid: str, record: list[str]) -> None:
    """Give ``vid`` a predecessor's ``ccsa`` ``record`` through ``ccpsa`` (speed,
    acceleration, x, y, time, controller acceleration, vx, vy, angle), as Plexe's
    applications do over V2V at every beacon. The fields pass as SUMO wrote them."""
    speed, acc, u, x, y, t, vx, vy, angle = record
    ls.vehicle.setParameter(
        vid, PREFIX + PRECEDING_DATA, ":".join((speed, acc, x, y, t, u, vx, vy, angle))
    )


def _fmt(v: Any) -> str:
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, int):
        return str(v)
    return repr(float(v))
