"""``njit`` for the package's compiled code, with a disk cache that knows its dependencies.

Numba keeps an ``@njit(cache=True)`` function's machine code in ``__pycache__`` next to its
source, valid while *that file* keeps its modification time and size. The engine's kernels
inline stages from other files (:mod:`platoonlab.step`, :mod:`platoonlab.comms.kernel`,
:mod:`platoonlab.model.limits`, ...), so an edit of a stage, or an update that changes a
stage but not the kernel's file, would leave the kernel's stale machine code in use.

Importing this module registers a cache locator for the package's own files whose stamp is
that of *every* package source with compiled code (the files that name ``njit``): a change
to any of them recompiles every kernel once, as a change of its own file would. Every
module of the package takes ``njit`` from here (a test checks that none takes it from
``numba`` directly). The locator is Numba's in-tree one otherwise; ``NUMBA_CACHE_DIR`` is
honoured as Numba honours it.
"""

from __future__ import annotations

import functools
import warnings
from pathlib import Path
from typing import Any

from numba import config, njit
from numba.core import caching
from numba.core.errors import NumbaExperimentalFeatureWarning
from numba.core.types import WrapperAddressProtocol

PACKAGE = Path(__file__).resolve().parent


@functools.cache
def package_stamp() -> tuple[tuple[str, int, int], ...]:
    """(path, mtime [ns], size) of every package source that names ``njit``, sorted."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        try:
            if "njit" not in path.read_text(encoding="utf-8"):
                continue
            st = path.stat()
        except OSError:
            continue
        out.append((str(path.relative_to(PACKAGE)), st.st_mtime_ns, st.st_size))
    return tuple(out)


def _in_package(py_file: str) -> bool:
    try:
        return Path(py_file).resolve().is_relative_to(PACKAGE)
    except (OSError, ValueError):
        return False


class PackageCacheLocator(caching.InTreeCacheLocator):
    """Numba's in-tree locator (or its ``NUMBA_CACHE_DIR`` one) for the package's files,
    stamped with :func:`package_stamp` instead of the one file's."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        super().__init__(py_func, py_file)  # type: ignore[no-untyped-call]
        cache_dir = getattr(config, "CACHE_DIR", "")
        if cache_dir:
            sub = self.get_suitable_cache_subpath(py_file)  # type: ignore[no-untyped-call]
            self._cache_path = str(Path(cache_dir) / sub)

    def get_source_stamp(self) -> Any:
        return ("platoonlab", package_stamp())

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> Any:
        if not _in_package(py_file):
            return None
        return super().from_function(py_func, py_file)  # type: ignore[no-untyped-call]


def _install() -> None:
    locators: list[Any] | None = getattr(caching.CacheImpl, "_locator_classes", None)
    if locators is not None and PackageCacheLocator not in locators:
        locators.insert(0, PackageCacheLocator)


_install()

# The engines take controller laws and channel-model draws as first-class functions, on
# purpose (FunctionAddress); Numba warns at every typing of one that the feature is
# experimental, which would reach every user's terminal.
warnings.filterwarnings(
    "ignore", message="First-class function type", category=NumbaExperimentalFeatureWarning
)


class FunctionAddress(WrapperAddressProtocol):
    """An ``@njit`` function as a first-class function of ``signature`` whose machine-code
    address is resolved once (Numba's wrapper address protocol).

    Compiled code takes such functions as arguments of type ``FunctionType(signature)``
    (a controller law, a channel model's draw), so one machine-code kernel serves every
    function of that signature, cached on disk. Handing a dispatcher to a compiled function
    called from Python instead makes Numba look its compiled version up at every call, which
    costs more than a short step (a SUMO step, a vehicle's control tick).
    """

    def __init__(self, fn: Any, signature: Any) -> None:
        cres = fn.get_compile_result(signature)  # compiles (or loads) it if needed
        self.fn = fn  # keeps the machine code alive
        self._signature = signature
        self._address = int(
            cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        )

    def __wrapper_address__(self) -> int:
        return self._address

    def signature(self) -> Any:
        return self._signature


__all__ = ["FunctionAddress", "njit"]
