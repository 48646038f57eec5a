"""The ``platoonlab`` command: parse arguments, call the library, print.

Every :class:`~platoonlab.errors.PlatoonlabError` becomes one line on stderr
(``platoonlab: <message>``) and exit status 2; nothing here holds logic of its own.
Subcommands live in :mod:`platoonlab.commands`, one module each, registered in
:data:`COMMANDS`.

Ctrl-C (SIGINT) ends any command with the line ``platoonlab: interrupted`` and exit status
130, whenever it arrives (:mod:`platoonlab.interrupt`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence
from typing import NoReturn

from platoonlab import __version__
from platoonlab.errors import Interrupted, PlatoonlabError
from platoonlab.interrupt import InterruptGuard

COMMANDS: dict[str, str] = {
    "analyze": "platoonlab.commands.analyze",
    "simulate": "platoonlab.commands.simulate",
    "map": "platoonlab.commands.map",
    "sweep": "platoonlab.commands.sweep",
    "launch": "platoonlab.commands.launch",
    "compare": "platoonlab.commands.compare",
    "identify": "platoonlab.commands.identify",
    "gcs": "platoonlab.commands.gcs",
    "design": "platoonlab.commands.design",
    "check": "platoonlab.commands.check",
    "crossval": "platoonlab.commands.crossval",
}
"""Subcommand name -> module with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``."""


class OneLineParser(argparse.ArgumentParser):
    """argparse with the project's error contract: one line on stderr and exit status 2
    (argparse's own prints the usage block first)."""

    def error(self, message: str) -> NoReturn:
        command = self.prog.removeprefix("platoonlab").strip()
        where = f"{command}: " if command else ""
        print(f"platoonlab: {where}{message} (see {self.prog} --help)", file=sys.stderr)
        raise SystemExit(2)


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; return its exit status (0, 1 for a failed run, 2 for bad input, 130).

    Called as the program (``argv`` None) the SIGINT handling stays in place until the
    process exits; called with ``argv`` (tests, scripts) the previous handler is put back.
    """
    return run_command(argv, InterruptGuard().install(program=argv is None))


def run_command(argv: Sequence[str] | None, guard: InterruptGuard) -> int:
    """:func:`main` with a guard already installed (``python -m platoonlab`` installs it
    before it imports this module)."""
    try:
        return _main(argv, guard)
    except BaseException:
        # A second SIGINT that came while the first was being reported.
        if guard.fired:
            return guard.report()
        raise
    finally:
        if argv is not None:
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
        return guard.report()
    return code


def _failure(exc: BaseException, guard: InterruptGuard) -> int:
    """The exit status for ``exc``, with its one line; re-raises what is not ours."""
    if isinstance(exc, Interrupted):
        # A command that said what its interruption kept.
        return guard.report(str(exc))
    if guard.fired:
        # KeyboardInterrupt itself, or what it became on its way up (an ImportError from a
        # C extension, an error of a library that caught and wrapped it).
        return guard.report()
    if isinstance(exc, PlatoonlabError):
        print(f"platoonlab: {exc}", file=sys.stderr)
        return exc.exit_code
    raise exc


if __name__ == "__main__":
    sys.exit(main())
