"""Ctrl-C for the command line: one line, exit status 130, whenever SIGINT arrives.

:class:`InterruptGuard` records that SIGINT came, so that whatever exception it turned into
on its way up (numba's C extensions turn a ``KeyboardInterrupt`` raised during their
initialisation into ``ImportError: initialization failed``) is reported as the interruption
it was. :func:`sigint_deferred` holds an interrupt back over a few steps that must not be cut in
two (renaming a set of outputs into place, starting a worker). This module imports only the
standard library's light modules, so ``python -m platoonlab`` installs
the guard before anything heavy loads.
"""

from __future__ import annotations

import atexit
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Protocol

INTERRUPTED = 130
"""Exit status after SIGINT: 128 + signal number 2."""


class InterruptGuard:
    """SIGINT handling for one command.

    Until the interruption has been reported (:meth:`report`), each SIGINT raises
    :class:`KeyboardInterrupt` in the main thread, as Python's default handler does, and is
    counted; afterwards SIGINT is ignored, so the clean-up and the one line are not
    interrupted in turn. ``KeyboardInterrupt`` raised in a finaliser, which Python prints as
    "Exception ignored in ...", is silenced.
    """

    def __init__(self) -> None:
        self.count = 0
        self.reported = False
        self._previous: object = None
        self._previous_hook = sys.unraisablehook

    @property
    def fired(self) -> bool:
        """Whether at least one SIGINT arrived."""
        return self.count > 0

    def install(self, *, program: bool = False) -> InterruptGuard:
        """Take over SIGINT, unless it is ignored (``nohup``, a shell's background job).

        ``program``: this process is the ``platoonlab`` program, and exits with 130 once
        interrupted. CPython remembers a ``KeyboardInterrupt`` that once escaped code it
        ran from C (as extension modules do while they initialise) and ends such a process
        by SIGINT, whatever status it was given; an exit hook registered now, before any
        other, runs last and ends the process with 130 instead.
        """
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            return self
        self._previous = signal.signal(signal.SIGINT, self._handle)
        sys.unraisablehook = self._unraisable
        if program:
            atexit.register(self._exit_interrupted)
        return self

    def restore(self) -> None:
        """Put back the SIGINT handling found at :meth:`install`."""
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)  # type: ignore[arg-type]
            self._previous = None
        sys.unraisablehook = self._previous_hook

    def report(self, message: str = "interrupted") -> int:
        """Print ``platoonlab: <message>`` (one line) and return :data:`INTERRUPTED`."""
        self.reported = True
        print(f"platoonlab: {message}", file=sys.stderr, flush=True)
        return INTERRUPTED

    def _handle(self, _signum: int, _frame: object) -> None:
        if self.reported:
            return
        self.count += 1
        raise KeyboardInterrupt

    def _unraisable(self, unraisable: sys.UnraisableHookArgs) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        self._previous_hook(unraisable)

    def _exit_interrupted(self) -> None:
        if self.reported:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(INTERRUPTED)


@contextmanager
def sigint_deferred() -> Iterator[None]:
    """Hold this process's SIGINT handler back for the ``with`` block, then run it.

    For short steps that must happen whole or not at all. Blocking the signal in one thread
    would not do: another thread takes it and Python still runs the handler in the main
    thread, so the main thread's handler itself is swapped for one that only notes the
    signal. Outside the main thread, where handlers cannot be set, a no-op.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[object] = []
    old = signal.signal(signal.SIGINT, lambda _sig, frame: came.append(frame))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)
        if came and callable(old):
            old(signal.SIGINT, came[0])  # type: ignore[arg-type]
        elif came and old == signal.SIG_DFL:
            signal.raise_signal(signal.SIGINT)  # the default action, now that it is back


class StopRequest(Protocol):
    """What a loop that runs until asked to stop polls: a ``threading.Event`` or a
    :class:`SignalStop`."""

    def is_set(self) -> bool: ...

    def set(self) -> None: ...

    def wait(self, timeout: float) -> bool: ...


class SignalStop:
    """A stop request set from a signal handler: the handler only appends to a list (no
    lock), so a second Ctrl-C or SIGTERM arriving while the first is handled, or while the
    main thread waits, cannot deadlock it (``threading.Event.set`` from a handler can: it
    takes the lock the interrupted ``Event.wait`` of the same thread holds)."""

    def __init__(self) -> None:
        self.signals: list[int] = []

    def handler(self, signum: int, _frame: object) -> None:
        self.signals.append(signum)

    def set(self) -> None:
        """Request the stop from code (not a signal)."""
        self.signals.append(0)

    def is_set(self) -> bool:
        return bool(self.signals)

    def wait(self, timeout: float) -> bool:
        if not self.signals:
            time.sleep(timeout)
        return self.is_set()
