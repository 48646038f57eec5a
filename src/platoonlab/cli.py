"""The ``platoonlab`` command: parse arguments, call the library, print.

Every :class:`~platoonlab.errors.PlatoonlabError` becomes one line on stderr
(``platoonlab: <message>``) and exit status 2; nothing here holds logic of its own.
Subcommands live in :mod:`platoonlab.commands`, one module each, registered in
:data:`COMMANDS`.

Ctrl-C (SIGINT) ends any command with the line ``platoonlab: interrupted`` and exit status
130 (128 + SIGINT, the shell's convention), whenever it arrives: while the command's
modules are imported (numba's C extensions turn a ``KeyboardInterrupt`` raised during their
initialisation into ``ImportError: initialization failed``), while the engine compiles, or
while it runs. :class:`InterruptGuard` records that the signal came, so whatever exception
it turned into on the way up is reported as the interruption it was.
"""

from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys
from collections.abc import Sequence
from types import FrameType
from typing import Any

from platoonlab import __version__
from platoonlab.errors import Interrupted, PlatoonlabError

COMMANDS: dict[str, str] = {
    "analyze": "platoonlab.commands.analyze",
    "simulate": "platoonlab.commands.simulate",
    "map": "platoonlab.commands.map",
    "sweep": "platoonlab.commands.sweep",
    "launch": "platoonlab.commands.launch",
    "compare": "platoonlab.commands.compare",
    "identify": "platoonlab.commands.identify",
    "gcs": "platoonlab.commands.gcs",
}
"""Subcommand name -> module with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``."""

INTERRUPTED = 130
"""Exit status after SIGINT: 128 + signal number 2."""


class InterruptGuard:
    """SIGINT handling for one command.

    Until the command has been interrupted, each SIGINT raises :class:`KeyboardInterrupt`
    in the main thread (as Python's default handler does) and is counted. Once the
    interruption has been reported (:meth:`settle`), further SIGINTs are ignored, so the
    clean-up and the one line are not interrupted in turn. ``KeyboardInterrupt`` raised in a
    finaliser, which Python reports as "Exception ignored in ...", is silenced.
    """

    def __init__(self) -> None:
        self.count = 0
        self.settled = False
        self._previous: Any = None
        self._previous_hook = sys.unraisablehook

    @property
    def fired(self) -> bool:
        """Whether at least one SIGINT arrived."""
        return self.count > 0

    def install(self) -> InterruptGuard:
        """Take over SIGINT, unless it is ignored (``nohup``, a shell's background job)."""
        if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
            return self
        self._previous = signal.signal(signal.SIGINT, self._handle)
        sys.unraisablehook = self._unraisable
        return self

    def restore(self) -> None:
        if self._previous is not None:
            signal.signal(signal.SIGINT, self._previous)
            self._previous = None
        sys.unraisablehook = self._previous_hook

    def settle(self) -> None:
        """From now on SIGINT is ignored (the command is on its way out)."""
        self.settled = True

    def _handle(self, _signum: int, _frame: FrameType | None) -> None:
        if self.settled:
            return
        self.count += 1
        raise KeyboardInterrupt

    def _unraisable(self, unraisable: Any) -> None:
        if isinstance(unraisable.exc_value, KeyboardInterrupt):
            return
        self._previous_hook(unraisable)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="platoonlab",
        description="Design, prove, simulate, run and compare CACC vehicle platoons.",
    )
    parser.add_argument("--version", action="version", version=f"platoonlab {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for name, module_name in COMMANDS.items():
        module = importlib.import_module(module_name)
        p = sub.add_parser(name, help=module.HELP, description=module.HELP)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def _interrupted(guard: InterruptGuard, message: str = "interrupted") -> int:
    guard.settle()
    print(f"platoonlab: {message}", file=sys.stderr, flush=True)
    return INTERRUPTED


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit status (0, 1 for a failed run, 2 for bad input, 130).

    Called as the program (``argv`` None) the SIGINT handling stays in place until the
    interpreter exits; called with ``argv`` (tests, scripts) the previous handler is put back.
    """
    guard = InterruptGuard().install()
    try:
        return _main(argv, guard)
    except BaseException:
        # A second SIGINT that came while the first was being reported.
        if guard.fired:
            return _interrupted(guard)
        raise
    finally:
        if argv is None:
            guard.settle()
        else:
            guard.restore()


def _main(argv: Sequence[str] | None, guard: InterruptGuard) -> int:
    try:
        parser = build_parser()
        args = parser.parse_args(argv)
        code: int = args._run(args)
    except BrokenPipeError:
        # The reader of stdout went away (`platoonlab analyze ... | head`): not an error.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except BaseException as exc:
        return _failure(exc, guard)
    if guard.fired:
        # The interrupt was swallowed somewhere below, yet it came: report it.
        return _interrupted(guard)
    return code


def _failure(exc: BaseException, guard: InterruptGuard) -> int:
    """The exit status for ``exc``, with its one line; re-raises what is not ours."""
    if isinstance(exc, Interrupted):
        # A command that said what its interruption kept.
        return _interrupted(guard, str(exc))
    if guard.fired:
        # KeyboardInterrupt itself, or what it became on its way up (an ImportError from a
        # C extension, an error of a library that caught and wrapped it).
        return _interrupted(guard)
    if isinstance(exc, PlatoonlabError):
        print(f"platoonlab: {exc}", file=sys.stderr)
        return exc.exit_code
    raise exc


if __name__ == "__main__":
    sys.exit(main())
