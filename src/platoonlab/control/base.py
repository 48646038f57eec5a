"""The one controller interface shared by the simulator, the batch engine and the runtime.

A controller is a class registered in :mod:`platoonlab.control.registry` with

``kind``
    its name in ``controller.kind``;
``Params``
    a pydantic model of its gains (validated from ``[controller]`` and ``[[vehicles]]``);
``memory``
    how many floats of internal state it keeps per vehicle (0 for a static law);
``law``
    a Numba ``@njit`` function with the signature of :func:`law_signature` below, so that
    the compiled engine can call it for many runs at once and the runtime can call the very
    same function from Python at 10 Hz;
``pack(gains, vehicle, config)``
    a classmethod returning the float64 parameter vector ``params`` that ``law`` reads;
``linearize(gains, vehicle, config)`` (optional)
    a classmethod returning the law's :class:`~platoonlab.control.linearization.Linearization`,
    which ``analyze`` and ``map`` need (:class:`Linearizable`); a controller without it can
    be simulated and launched, not analysed.

The *view* a law sees is the platoon as vehicle ``i`` knows it: arrays of length ``N``
(every vehicle, leader included) in which only the entries of ``i`` itself and of its
neighbours ``nbrs`` are meaningful, and ``known[j]`` says whether vehicle ``j``'s entry
holds data (own entry always true). ``p, v, a`` are position of the front bumper [m],
speed [m/s] and acceleration [m/s^2]; ``u`` the commanded acceleration each vehicle last
broadcast [m/s^2]. ``gap`` and ``gap_rate`` are the vehicle's own range sensor (rear of
the predecessor to its front [m], and its time derivative [m/s]; NaN when there is none).
``headway``, ``standstill`` and ``length`` are the spacing policy and the vehicle lengths of
the whole platoon. ``mem`` is the vehicle's internal state (updated in place) and ``dt``
the time since the law's previous call [s].
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

import numpy as np
import numpy.typing as npt
from pydantic import BaseModel

from platoonlab.control.linearization import Linearization

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
BoolArray = npt.NDArray[np.bool_]


def law_signature(
    i: int,
    nbrs: IntArray,
    p: FloatArray,
    v: FloatArray,
    a: FloatArray,
    u: FloatArray,
    known: BoolArray,
    gap: float,
    gap_rate: float,
    headway: FloatArray,
    standstill: FloatArray,
    length: FloatArray,
    params: FloatArray,
    mem: FloatArray,
    dt: float,
) -> float:
    """Documentation of the law signature; returns the commanded acceleration u_i [m/s^2]."""
    raise NotImplementedError


class Controller(Protocol):
    """What every controller class provides (see the module docstring)."""

    kind: ClassVar[str]
    Params: ClassVar[type[BaseModel]]
    memory: ClassVar[int]
    law: ClassVar[Any]

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> FloatArray: ...


class Linearizable(Controller, Protocol):
    """A controller that offers its linearisation to the analysis."""

    @classmethod
    def linearize(cls, gains: BaseModel, vehicle: Any, config: Any) -> Linearization: ...


def believed_tau(vehicle: Any, config: Any) -> float:
    """The lag τ [s] a controller of ``vehicle`` assumes: ``controller.assumed_tau`` when set
    (model mismatch), else the vehicle's own (plant) τ. For ``pack`` of τ-aware laws."""
    assumed = getattr(config.controller, "assumed_tau", None)
    return float(vehicle.tau if assumed is None else assumed)


def pack_vehicles(cls: Any, gains: Any, config: Any) -> FloatArray:
    """Parameter vectors of every vehicle, stacked ``(N, P)``: ``cls.pack`` per vehicle with
    its own gains (``gains=None``) or the given ``gains`` for all (the fallback's)."""
    rows = [
        np.asarray(cls.pack(v.gains if gains is None else gains, v, config), dtype=np.float64)
        for v in config.vehicles
    ]
    width = max([1, *(r.size for r in rows)])
    out = np.zeros((len(rows), width))
    for i, r in enumerate(rows):
        out[i, : r.size] = r
    return out
