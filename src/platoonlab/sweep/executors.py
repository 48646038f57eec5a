"""Where sweep chunks run: a registry of executors behind one small interface.

``local``
    processes on this machine (``concurrent.futures``), all cores by default; the workers
    ignore Ctrl-C, die with their parent (:mod:`platoonlab.sweep.workers`) and are ended at
    once when the sweep stops on an error or an interrupt;
``dask``
    a Dask distributed cluster: an existing scheduler (``--scheduler tcp://HOST:8786``) or
    a local cluster started for the sweep (``--dask-local N``);
``serial``
    in this process (debugging, tiny sweeps).

Each executor maps a picklable function over chunks and yields results as they finish, in
any order; results carry their run ids, so the order does not matter and every executor
gives the same table.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from contextlib import AbstractContextManager
from dataclasses import dataclass
from typing import Any, Protocol

from platoonlab.errors import ConfigError
from platoonlab.sweep.workers import WorkerContext, init_worker

Task = Callable[[Any], Any]


class Executor(Protocol):
    """Runs ``fn`` on every item and yields the results as they complete."""

    def __enter__(self) -> Executor: ...
    def __exit__(self, *exc: object) -> None: ...
    def imap_unordered(self, fn: Task, items: Iterable[Any]) -> Iterator[Any]: ...


@dataclass
class SerialExecutor(AbstractContextManager["SerialExecutor"]):
    def __exit__(self, *exc: object) -> None:
        return None

    def imap_unordered(self, fn: Task, items: Iterable[Any]) -> Iterator[Any]:
        for item in items:
            yield fn(item)


@dataclass
class LocalExecutor(AbstractContextManager["LocalExecutor"]):
    workers: int | None = None
    _pool: ProcessPoolExecutor | None = None
    _context: WorkerContext | None = None

    def __enter__(self) -> LocalExecutor:
        # "spawn": workers must not inherit threads (rich's live display, Zenoh) by fork.
        self._context = WorkerContext()
        self._pool = ProcessPoolExecutor(
            max_workers=self.workers or os.cpu_count() or 1,
            mp_context=self._context,
            initializer=init_worker,
            initargs=(os.getpid(),),
        )
        return self

    def __exit__(self, *exc: object) -> None:
        if self._pool is None or self._context is None:
            return
        if exc and exc[0] is not None:
            # Stopped by an error or Ctrl-C: end the workers now instead of waiting for
            # their chunks (finished chunks are already stored), and before the pool lets go
            # of its queues: their named semaphores are unlinked then, and a worker still
            # starting would print a FileNotFoundError traceback while it unpickles them.
            self._context.terminate_all()
        self._pool.shutdown(wait=True, cancel_futures=True)
        self._pool = None

    def imap_unordered(self, fn: Task, items: Iterable[Any]) -> Iterator[Any]:
        assert self._pool is not None, "use LocalExecutor in a with block"
        # Keep a bounded number of chunks in flight so an interrupt loses little work.
        pending: set[Future[Any]] = set()
        limit = 2 * (self.workers or os.cpu_count() or 1)
        it = iter(items)
        for item in it:
            pending.add(self._pool.submit(fn, item))
            if len(pending) >= limit:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    yield f.result()
        while pending:
            done, pending = wait(pending, return_when=FIRST_COMPLETED)
            for f in done:
                yield f.result()


@dataclass
class DaskExecutor(AbstractContextManager["DaskExecutor"]):
    scheduler: str | None = None
    local_workers: int | None = None
    _client: Any = None
    _cluster: Any = None

    def __enter__(self) -> DaskExecutor:
        from distributed import Client, LocalCluster

        if self.scheduler is not None:
            try:
                self._client = Client(self.scheduler, timeout="10s")  # type: ignore[no-untyped-call]
            except (OSError, TimeoutError) as exc:
                raise ConfigError(
                    f"--scheduler: cannot reach the Dask scheduler {self.scheduler!r}: {exc}"
                ) from None
        else:
            self._cluster = LocalCluster(  # type: ignore[no-untyped-call]
                n_workers=self.local_workers or 1,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address=None,
            )
            self._client = Client(self._cluster)  # type: ignore[no-untyped-call]
        return self

    def __exit__(self, *exc: object) -> None:
        if self._client is not None:
            self._client.close()
        if self._cluster is not None:
            self._cluster.close()

    def imap_unordered(self, fn: Task, items: Iterable[Any]) -> Iterator[Any]:
        from distributed import as_completed

        futures = self._client.map(fn, list(items), pure=False)
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            yield future.result()


EXECUTORS: dict[str, Callable[[int | None, str | None], Executor]] = {
    "local": lambda workers, _scheduler: LocalExecutor(workers=workers),
    "dask": lambda workers, scheduler: DaskExecutor(scheduler=scheduler, local_workers=workers),
    "serial": lambda _workers, _scheduler: SerialExecutor(),
}
"""Executor name -> factory(workers, scheduler)."""


def make_executor(
    name: str, *, workers: int | None = None, scheduler: str | None = None
) -> Executor:
    """Build the executor ``name`` (see :data:`EXECUTORS`)."""
    try:
        factory = EXECUTORS[name]
    except KeyError:
        known = ", ".join(EXECUTORS)
        raise ConfigError(f"--executor: unknown executor {name!r} (known: {known})") from None
    return factory(workers, scheduler)
