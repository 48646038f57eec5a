"""Local worker processes that leave Ctrl-C to their parent and die with it.

A terminal's Ctrl-C sends SIGINT to the whole foreground process group, workers included;
the parent decides what an interrupt means (stop, keep the finished runs), so workers
ignore it. They start with SIGINT blocked (:class:`WorkerContext`: the signal mask survives
``fork``/``exec``, the trick :mod:`multiprocessing.resource_tracker` uses for itself), so a
Ctrl-C that comes while a worker is still importing is held, then discarded once
:func:`init_worker` has set it to ignored.

A worker must not outlive its parent: after a SIGKILL of ``platoonlab sweep`` the workers
of a :class:`concurrent.futures.ProcessPoolExecutor` wait for work forever (each holds both
ends of the task queue, so none sees end-of-file). On Linux :func:`init_worker` asks the
kernel for SIGKILL when the parent dies (``prctl(PR_SET_PDEATHSIG)``, see prctl(2)); where
there is no ``prctl``, a daemon thread polls ``os.getppid()`` every
:data:`PARENT_POLL` seconds. Either way the race with a parent that died before the worker
got that far is closed by comparing ``os.getppid()`` with the pid the parent gave.
:mod:`multiprocessing`'s resource tracker has no hook for this; it exits by itself when the
last process holding its pipe (the parent and the workers) is gone.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from multiprocessing.context import SpawnContext, SpawnProcess
from typing import Any

from platoonlab.interrupt import sigint_deferred

PR_SET_PDEATHSIG = 1
"""prctl(2) option: signal to deliver to this process when its parent dies (linux/prctl.h)."""

PARENT_POLL = 0.5
"""Period [s] of the parent check where there is no ``prctl``."""


@contextmanager
def sigint_blocked() -> Iterator[None]:
    """Block SIGINT in this thread for the ``with`` block (no-op without pthread_sigmask)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


class WorkerProcess(SpawnProcess):
    """A spawned process that starts with SIGINT blocked.

    A Ctrl-C in the parent while it starts a worker is acted on once the worker has its
    start-up data: an interrupt between the spawn and the write of that data would leave
    the child reading a closed pipe (``EOFError`` traceback on the terminal) with no pid
    for :meth:`WorkerContext.terminate_all` to end.
    """

    def start(self) -> None:
        with sigint_deferred(), sigint_blocked():
            super().start()


class WorkerContext(SpawnContext):
    """The "spawn" context (workers must not inherit threads by fork) making
    :class:`WorkerProcess` es, and remembering them so that they can be ended at once."""

    def __init__(self) -> None:
        super().__init__()
        self.started: list[WorkerProcess] = []

    def Process(self, *args: Any, **kwargs: Any) -> WorkerProcess:  # type: ignore[override]  # noqa: N802 (multiprocessing's name)
        proc = WorkerProcess(*args, **kwargs)
        self.started.append(proc)
        return proc

    def terminate_all(self, timeout: float = 5.0) -> None:
        """SIGTERM every live worker, wait up to ``timeout`` [s], SIGKILL what is left."""
        live = [p for p in self.started if p.pid is not None and p.is_alive()]
        for p in live:
            p.terminate()
        end = time.monotonic() + timeout
        for p in live:
            p.join(max(0.0, end - time.monotonic()))
            if p.is_alive():
                p.kill()
                p.join()


def _set_parent_death_signal(sig: int) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux only)."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        return int(libc.prctl(PR_SET_PDEATHSIG, sig, 0, 0, 0)) == 0
    except (OSError, AttributeError):
        return False


def watch_parent(parent: int, period: float = PARENT_POLL) -> threading.Thread:
    """A daemon thread that ends this process as soon as ``os.getppid()`` is not ``parent``."""

    def poll() -> None:
        while os.getppid() == parent:
            time.sleep(period)
        os._exit(1)

    thread = threading.Thread(target=poll, name="parent-watch", daemon=True)
    thread.start()
    return thread


def init_worker(parent: int) -> None:
    """Initializer of every local worker: ignore SIGINT, die with the process ``parent``."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        # A Ctrl-C held while the worker started is discarded now that it is ignored.
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if not _set_parent_death_signal(signal.SIGKILL):
        watch_parent(parent)
    if os.getppid() != parent:
        # The parent died before the kernel was told to watch it.
        os._exit(1)
