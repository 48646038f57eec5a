"""The ``platoonlab`` command: parse arguments, call the library, print.

Every :class:`~platoonlab.errors.PlatoonlabError` becomes one line on stderr
(``platoonlab: <message>``) and exit status 2; nothing here holds logic of its own.
Subcommands live in :mod:`platoonlab.commands`, one module each, registered in
:data:`COMMANDS`.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from platoonlab import __version__
from platoonlab.errors import PlatoonlabError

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
}
"""Subcommand name -> module with ``HELP``, ``add_arguments(parser)`` and ``run(args) -> int``."""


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


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        code: int = args._run(args)
    except PlatoonlabError as exc:
        print(f"platoonlab: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print("platoonlab: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader of stdout went away (`platoonlab analyze ... | head`): not an error.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    return code


if __name__ == "__main__":
    sys.exit(main())
