"""The commands' one progress bar: rich, on stderr, shown only once the work takes > ``after`` s.

Quick runs print nothing; a long one shows what it is doing and for how long. The bar is
transient (erased when done), so stdout and the final stderr stay clean; it is drawn on a
terminal only. ``simulate``, ``analyze`` and ``map`` count steps or points, ``sweep`` counts
runs with the time remaining, and ``design`` (whose search has no known length) shows a
spinner and its last step.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

AFTER = 1.0
"""Delay before the bar appears [s]: work done sooner prints nothing."""


class DelayedProgress:
    """``with DelayedProgress(3, "simulating").shown() as bar: bar.step("writing")``.

    ``total`` is the number of units of work, or ``None`` when unknown (a spinner instead of
    a bar); ``eta`` adds the estimated time remaining; ``enabled=False`` (``--no-progress``,
    ``--json``) never shows anything.
    """

    def __init__(
        self,
        total: int | None,
        description: str = "working",
        *,
        after: float = AFTER,
        eta: bool = False,
        enabled: bool = True,
    ) -> None:
        from rich.console import Console
        from rich.progress import Progress

        console = Console(stderr=True)
        # Off a terminal (a log file, a pipe) the bar cannot redraw; rich would leave an
        # empty line behind, so nothing is shown there (and, disabled, nothing is made).
        self._bar: Progress | None = None
        if enabled and console.is_terminal:
            self._bar = Progress(*_columns(total, eta), console=console, transient=True)
            self._task = self._bar.add_task(description, total=total)
        self._after = after
        self._lock = threading.Lock()
        self._started = False

    def _start(self) -> None:
        with self._lock:
            if self._bar is not None:
                self._bar.start()
                self._started = True

    def _update(self, **fields: Any) -> None:
        if self._bar is not None:
            self._bar.update(self._task, **fields)

    def step(self, description: str) -> None:
        """One unit of work done; ``description`` names the next."""
        self._update(advance=1, description=description)

    def update(self, description: str, done: int, total: int) -> None:
        """``done`` of ``total`` units done; ``description`` names the current one."""
        self._update(completed=done, total=total, description=description)

    def count(self, done: int, total: int) -> None:
        """``done`` of ``total`` units done, the description kept (a sweep's callback)."""
        self._update(completed=done, total=total)

    def say(self, description: str) -> None:
        """What is being done now, for work of unknown length (``design``'s search)."""
        self._update(description=description)

    @contextmanager
    def shown(self) -> Iterator[DelayedProgress]:
        """The bar appears after the delay (a timer thread, only when it can be drawn) and
        is erased when the block ends, on an exception too."""
        timer = None
        if self._bar is not None:
            timer = threading.Timer(self._after, self._start)
            timer.daemon = True
            timer.start()
        try:
            yield self
        finally:
            if timer is not None:
                timer.cancel()
            with self._lock:
                if self._bar is not None and self._started:
                    self._bar.stop()  # a bar never shown must not print its final newline
                    self._started = False


def _columns(total: int | None, eta: bool) -> list[Any]:
    """A spinner and the message for unknown work; else the message, bar, count and time."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        SpinnerColumn,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    if total is None:
        return [SpinnerColumn(), TextColumn("{task.description}"), TimeElapsedColumn()]
    columns: list[Any] = [
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
    ]
    if eta:
        columns.append(TimeRemainingColumn())
    return columns
