"""Views without reference counting, for the engine's hot loop.

A Numba slice ``a[i:j]`` increments and decrements its parent's reference count, two
atomic operations that cost about as much as the linear law itself when made at every
step for every vehicle. :func:`part` makes the same view from the raw data pointer, with
no owner: it is only valid while ``a`` is alive, which the engine guarantees (its arrays
live for the whole run and laws cannot keep a view beyond their call).
"""

from __future__ import annotations

from typing import Any

from numba import types
from numba.extending import intrinsic
from numba.np.numpy_support import carray

from platoonlab.jit import njit


@intrinsic
def _pointer_at(_typingctx: Any, arr: Any, index: Any) -> Any:
    """``&arr[index]`` of a contiguous 1-D array, as a typed C pointer."""
    if not (isinstance(arr, types.Array) and arr.ndim == 1 and arr.layout == "C"):
        return None
    if not isinstance(index, types.Integer):
        return None
    sig = types.CPointer(arr.dtype)(arr, index)  # type: ignore[no-untyped-call]

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        ary = context.make_array(signature.args[0])(context, builder, args[0])
        return builder.gep(ary.data, [args[1]])

    return sig, codegen


@njit(cache=True, inline="always")
def part(arr: Any, start: int, stop: int) -> Any:
    """``arr[start:stop]`` (contiguous 1-D, ``0 <= start <= stop <= len(arr)``) without an
    owner; see the module docstring for when this is safe."""
    # numba's @intrinsic hides the typing context argument from callers
    return carray(_pointer_at(arr, start), stop - start)  # type: ignore[call-arg]
