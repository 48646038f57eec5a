"""The signature every controller law is compiled for, and a law as a first-class function.

A law (see :func:`platoonlab.control.base.law_signature`) is an ``@njit`` function
``law(i, nbrs, p, v, a, u, known, gap, gap_rate, headway, standstill, length, params,
mem, dt) -> u_i``. Compiling the engines for the law's *type* (:data:`LAW_TYPE`) rather
than for each law object keeps one machine-code step for every controller, cached on disk
across processes.
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.core.types import FunctionType

from platoonlab.jit import FunctionAddress

_f = types.float64
LAW_SIGNATURE = _f(
    types.int64,
    types.int64[:],
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    types.boolean[:],
    _f,
    _f,
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    _f,
)
"""Numba signature of a controller law (see :func:`platoonlab.control.base.law_signature`)."""
LAW_TYPE = FunctionType(LAW_SIGNATURE)


class LawAddress(FunctionAddress):
    """A controller law as a first-class function of :data:`LAW_SIGNATURE`, its address
    resolved once (:class:`platoonlab.jit.FunctionAddress`)."""

    def __init__(self, law: Any) -> None:
        super().__init__(law, LAW_SIGNATURE)
        self.law = law
