"""Result writers: trajectories (Parquet or CSV), summaries (JSON), all written atomically.

:class:`AtomicDir` gives each output file a temporary name in the target folder and
renames them all at the end; if anything fails on the way, the temporaries are removed,
folders it created are removed again, and files already in the folder are left as they
were. A temporary's name carries the pid of its writer (``.NAME.PID-XXXXXXXX.tmp``), so
those of a killed process, which had no chance to remove them, are removed by the next
:func:`atomic_dir` on that folder. :func:`check_output_dir` and :func:`check_output_file`
tell, before any work, whether an output can be written at all.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import tempfile
import uuid
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from platoonlab.errors import InputError
from platoonlab.interrupt import sigint_deferred

if TYPE_CHECKING:
    import pandas as pd

FrameWriter = Callable[["pd.DataFrame", Path], None]


def _parquet(frame: pd.DataFrame, path: Path) -> None:
    frame.to_parquet(path, index=False)


def _csv(frame: pd.DataFrame, path: Path) -> None:
    frame.to_csv(path, index=False, float_format="%.9g")


FORMATS: dict[str, tuple[str, FrameWriter]] = {
    "parquet": (".parquet", _parquet),
    "csv": (".csv", _csv),
}
"""Registry of table formats: name -> (file suffix, writer)."""


def jsonable(value: Any) -> Any:
    """``value`` with non-finite floats replaced by None (strict JSON has no NaN or inf)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    return value


def write_json(data: Any, path: Path) -> None:
    path.write_text(json.dumps(jsonable(data), indent=2, allow_nan=False) + "\n", "utf-8")


def write_table(frame: pd.DataFrame, path: Path, fmt: str) -> None:
    """Write ``frame`` in format ``fmt`` (a key of :data:`FORMATS`) to ``path``."""
    try:
        _, writer = FORMATS[fmt]
    except KeyError:
        raise InputError(f"--format: must be one of {', '.join(FORMATS)}, got {fmt!r}") from None
    writer(frame, path)


def _existing_ancestor(path: Path) -> Path:
    p = path.absolute()
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def _check_writable(target: Path, option: str) -> None:
    """Can ``target`` (a folder or file, maybe not there yet) be created or written?"""
    base = _existing_ancestor(target if not target.exists() else target.parent)
    if not base.is_dir():
        raise InputError(f"{option}: cannot write {target}: {base} is not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".platoonlab-probe-", dir=base)
    except OSError as exc:
        raise InputError(
            f"{option}: cannot write {target}: {exc.strerror or exc} (in {base})"
        ) from None
    os.close(fd)
    Path(probe).unlink()


def check_output_dir(directory: Path, option: str = "-o") -> None:
    """Raise :class:`InputError` unless ``directory`` is, or can be made, a writable folder.

    Call it before the work whose results go there; it creates nothing.
    """
    if directory.exists() and not directory.is_dir():
        raise InputError(f"{option}: {directory} exists and is not a folder")
    if directory.is_dir():
        _check_writable(directory / ".probe", option)
    else:
        _check_writable(directory, option)


def check_output_file(path: Path, option: str = "-o") -> None:
    """Raise :class:`InputError` unless the file ``path`` can be written (replaced if there).

    Call it before the work whose result goes there; it creates nothing.
    """
    if path.is_dir():
        raise InputError(f"{option}: {path} is a folder, not a file")
    if path.exists() and not path.is_file():
        raise InputError(f"{option}: {path} exists and is not a regular file")
    _check_writable(path, option)


class AtomicDir:
    """Collects files written under temporary names; :meth:`commit` renames them."""

    def __init__(self, directory: Path) -> None:
        self.directory = directory
        self._pending: list[tuple[Path, Path]] = []

    def path(self, name: str) -> Path:
        """A temporary path to write the file ``name`` to."""
        final = self.directory / name
        tmp = self.directory / f".{name}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp"
        self._pending.append((tmp, final))
        return tmp

    def commit(self) -> list[Path]:
        """Rename every file into place; a Ctrl-C meanwhile acts once all are (all or none)."""
        with sigint_deferred():
            return self._commit()

    def _commit(self) -> list[Path]:
        out: list[Path] = []
        for tmp, final in self._pending:
            try:
                tmp.replace(final)
            except OSError as exc:
                self._pending = self._pending[len(out) :]
                self.discard()
                raise InputError(f"{final}: cannot write: {exc.strerror or exc}") from None
            out.append(final)
        self._pending.clear()
        return out

    def discard(self) -> None:
        for tmp, _ in self._pending:
            tmp.unlink(missing_ok=True)
        self._pending.clear()


def _missing_dirs(directory: Path) -> list[Path]:
    """The folders ``mkdir(parents=True)`` would create, outermost first."""
    out = []
    p = directory.absolute()
    while not p.exists() and p != p.parent:
        out.append(p)
        p = p.parent
    return out[::-1]


_TEMPORARY = re.compile(r"^\..+\.(\d+)-[0-9a-f]{8}\.tmp$")


def _pid_alive(pid: int) -> bool:
    if os.name == "nt":
        return True  # os.kill(pid, 0) would terminate it there: keep the file
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True  # exists, owned by someone else
    return True


def remove_stale_temporaries(directory: Path) -> list[Path]:
    """Remove the temporaries of :class:`AtomicDir` writers that are no longer running."""
    removed = []
    for path in directory.glob(".*.tmp"):
        match = _TEMPORARY.match(path.name)
        if match and not _pid_alive(int(match.group(1))):
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


@contextmanager
def atomic_dir(directory: Path) -> Iterator[AtomicDir]:
    """``with atomic_dir(d) as out: write to out.path(name)``; renamed on success only.

    On failure nothing is left: the temporaries are removed, and so are the folders this
    call created.
    """
    created = _missing_dirs(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{directory}: cannot create the folder: {exc.strerror or exc}") from None
    remove_stale_temporaries(directory)
    out = AtomicDir(directory)
    try:
        yield out
        out.commit()
    except BaseException:
        out.discard()
        for folder in reversed(created):
            with contextlib.suppress(OSError):
                folder.rmdir()
        raise
