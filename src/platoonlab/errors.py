"""The small exception family of platoonlab.

Each error subclasses a built-in so that callers can catch it either way; the CLI turns
every :class:`PlatoonlabError` into one line on stderr and a non-zero exit status.
"""

from __future__ import annotations


class PlatoonlabError(Exception):
    """Base of every error platoonlab raises on purpose."""

    exit_code: int = 2


class ConfigError(PlatoonlabError, ValueError):
    """A configuration file or value is invalid; the message names the dotted field."""


class InputError(PlatoonlabError, ValueError):
    """An input file (trajectory, bag, sweep file, ...) is missing or malformed."""


class AnalysisError(PlatoonlabError, ArithmeticError):
    """An analysis could not be carried out (e.g. a degenerate system)."""


class SimulationError(PlatoonlabError, RuntimeError):
    """A simulation could not be set up or run."""


class Interrupted(PlatoonlabError):  # noqa: N818 (the user's choice, not an error)
    """The user stopped a command (Ctrl-C); the message says what was kept."""

    exit_code = 130
