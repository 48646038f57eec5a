"""The commands' progress bar: rich, on stderr, shown only once the work takes > ``after`` s.

Quick runs print nothing; a long one shows what it is doing and for how long. The bar is
transient (erased when done), so stdout and the final stderr stay clean; it is drawn on a
terminal only.
"""

from __future__ import annotations

import threading
from collections.abc import Iterator
from contextlib import contextmanager


class DelayedProgress:
    """``with DelayedProgress(total, "simulating").shown() as bar: bar.step("writing")``."""

    def __init__(self, total: int, description: str = "working", after: float = 1.0) -> None:
        from rich.console import Console
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
        )

        console = Console(stderr=True)
        # Off a terminal (a log file, a pipe) the bar cannot redraw; rich would leave an
        # empty line behind, so nothing is shown there.
        self._interactive = console.is_terminal
        self._bar = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TimeElapsedColumn(),
            console=console,
            transient=True,
        )
        self._task = self._bar.add_task(description, total=total)
        self._lock = threading.Lock()
        self._started = False
        self._timer = threading.Timer(after, self._start)
        self._timer.daemon = True

    def _start(self) -> None:
        if not self._interactive:
            return
        with self._lock:
            self._bar.start()
            self._started = True

    def step(self, description: str) -> None:
        """One unit of work done; ``description`` names the next."""
        self._bar.update(self._task, advance=1, description=description)

    def update(self, description: str, done: int, total: int) -> None:
        """``done`` of ``total`` units done; ``description`` names the current one."""
        self._bar.update(self._task, completed=done, total=total, description=description)

    @contextmanager
    def shown(self) -> Iterator[DelayedProgress]:
        self._timer.start()
        try:
            yield self
        finally:
            self._timer.cancel()
            with self._lock:
                if self._started:  # a bar never shown must not print its final newline
                    self._bar.stop()
                    self._started = False
