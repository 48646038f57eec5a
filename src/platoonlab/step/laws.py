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


class LawAddress:
    """A controller law as a first-class function whose machine-code address is resolved
    once (Numba's wrapper address protocol). Handing the law's dispatcher to a compiled
    step called from Python instead makes Numba look its compiled version up at every
    call, which costs more than the step itself (a SUMO step, a vehicle's control tick)."""

    def __init__(self, law: Any) -> None:
        cres = law.get_compile_result(LAW_SIGNATURE)  # compiles (or loads) it if needed
        self.law = law  # keeps the machine code alive
        self._address = int(
            cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        )

    def __wrapper_address__(self) -> int:
        return self._address
