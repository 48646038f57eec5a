"""The SUMO installation: libsumo in-process, the SUMO binaries, one running simulation.

SUMO is an optional extra (``pip install 'platoonlab[sumo]'``: ``eclipse-sumo`` ships the
binaries, ``libsumo`` the in-process Python binding). Everything that touches it goes
through :func:`libsumo` and :class:`Session`, so a missing installation or a SUMO error
surfaces as one :class:`~platoonlab.errors.SimulationError` line.
"""

from __future__ import annotations

import contextlib
import io
import shutil
import sys
from collections.abc import Iterator, Sequence
from functools import cache
from pathlib import Path
from types import ModuleType

from platoonlab.errors import SimulationError

MISSING = "SUMO is not installed: pip install 'platoonlab[sumo]'"


@cache
def libsumo() -> ModuleType:
    """The ``libsumo`` module; :class:`SimulationError` if the extra is not installed."""
    # libsumo prints a pyarrow ABI notice on stdout at import; it concerns SUMO's own
    # Parquet output, which we do not use, and must not pollute our command's output.
    with contextlib.redirect_stdout(io.StringIO()):
        try:
            import libsumo as binding
        except ImportError:
            raise SimulationError(MISSING) from None
    module: ModuleType = binding
    return module


@cache
def sumo_home() -> Path:
    """SUMO_HOME of the ``eclipse-sumo`` wheel."""
    try:
        import sumo
    except ImportError:
        raise SimulationError(MISSING) from None
    return Path(sumo.SUMO_HOME)


def binary(name: str) -> Path:
    """Path of the SUMO tool ``name`` (``netgenerate``, ``sumo``)."""
    candidate = sumo_home() / "bin" / name
    if candidate.is_file():
        return candidate
    found = shutil.which(name, path=str(Path(sys.executable).parent))
    if found is None:
        raise SimulationError(f"SUMO tool {name!r} not found in {candidate.parent}")
    return Path(found)


def available() -> bool:
    """Is the SUMO extra installed?"""
    try:
        libsumo()
        sumo_home()
    except SimulationError:
        return False
    return True


def first_error_line(exc: BaseException) -> str:
    """SUMO's messages span lines ("Error: ...\\nQuitting"); keep the first useful one."""
    for line in str(exc).splitlines():
        text = line.strip().removeprefix("Error:").strip()
        if text and not text.startswith("Quitting"):
            return text
    return type(exc).__name__


_RUNNING: list[bool] = []


@contextlib.contextmanager
def session(args: Sequence[str]) -> Iterator[ModuleType]:
    """Start SUMO in-process with command-line ``args`` (without the binary) and close it.

    libsumo holds one simulation per process: a second concurrent session is an error.
    SUMO's own errors (a bad network, an unknown edge) become one :class:`SimulationError`.
    """
    ls = libsumo()
    if _RUNNING:
        raise SimulationError("a SUMO simulation is already running in this process")
    try:
        ls.start([str(binary("sumo")), *args])
    except ls.TraCIException as exc:
        raise SimulationError(f"SUMO could not start: {first_error_line(exc)}") from None
    _RUNNING.append(True)
    try:
        yield ls
    finally:
        _RUNNING.clear()
        with contextlib.suppress(ls.TraCIException):
            ls.close()
