"""Numba's disk cache as the engine sees it: is a kernel compiled yet, and saying so.

The engine's kernels are ``@njit(cache=True)``: their machine code is kept in the
``__pycache__`` folder next to their source, one entry per signature and CPU, valid while
the source file keeps its modification time and size. The first run of a kernel compiles
it (20-60 s, more on a loaded machine); every later run, in any process, loads it (well
under a second). ``python -m platoonlab.warmup`` (run by ``make install``) fills the cache.

:func:`cached` asks the cache whether a kernel's entry exists without loading it, so the
engine can tell the user what a long wait is (:func:`announce`) rather than sitting
silent; it reads two of Numba's private attributes and answers ``None`` (unknown) if a
Numba release renames them, in which case :func:`announce` falls back to a timer.
"""

from __future__ import annotations

import sys
import threading
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

from numba.core.caching import NullCache

NOTICE = "platoonlab: compiling the simulation engine once ({what}), cached for later runs"
"""The line written to stderr before a kernel is compiled (``{what}``: the kernel and how
long it takes)."""

SLOW_AFTER = 2.0
"""[s] when the cache cannot be asked, the notice appears if loading takes longer than this."""


def cached(dispatcher: Any, sig: Sequence[Any]) -> bool | None:
    """Whether ``dispatcher`` (an ``@njit`` function) has machine code for argument types
    ``sig``, in memory or in its disk cache; ``None`` when Numba's cache cannot be asked."""
    key_sig = tuple(sig)
    try:
        if key_sig in dispatcher.overloads:
            return True
        cache: Any = dispatcher._cache
        if isinstance(cache, NullCache):
            return False  # no cache=True: it compiles in every process
        key = cache._index_key(key_sig, dispatcher.targetctx.codegen())
        index = cache._cache_file._load_index()
    except (AttributeError, TypeError):
        return None
    return key in index


_quiet = threading.local()


@contextmanager
def quiet() -> Iterator[None]:
    """No notices from :func:`announce` inside (for ``platoonlab.warmup``, which says itself
    what it compiles)."""
    before = getattr(_quiet, "on", False)
    _quiet.on = True
    try:
        yield
    finally:
        _quiet.on = before


def _write(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def ensure_compiled(dispatcher: Any, sig: Sequence[Any], what: str) -> Any:
    """Compile ``dispatcher`` for argument types ``sig`` (or load it from the disk cache),
    with :func:`announce` around it; return the compiled entry point."""
    with announce(what, cached(dispatcher, sig)):
        return dispatcher.compile(tuple(sig))


@contextmanager
def announce(what: str, is_cached: bool | None) -> Iterator[None]:
    """Around the first call of a kernel: write :data:`NOTICE` on stderr at once if the
    kernel is not cached (``is_cached`` from :func:`cached`), nothing if it is, and after
    :data:`SLOW_AFTER` seconds of waiting if that is unknown."""
    if getattr(_quiet, "on", False):
        yield
        return
    line = NOTICE.format(what=what)
    if is_cached is False:
        _write(line)
    timer = None
    if is_cached is None:
        timer = threading.Timer(SLOW_AFTER, _write, (line,))
        timer.daemon = True
        timer.start()
    try:
        yield
    finally:
        if timer is not None:
            timer.cancel()
