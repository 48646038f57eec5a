"""Sweep results on disk: one Parquet part per finished chunk, merged at the end.

``DIR/parts/part-*.parquet`` are written atomically (temporary name, then rename) as chunks
finish, so an interrupted sweep (crash, Ctrl-C, SIGKILL) loses at most the chunks in
flight; a rerun reads the parts, skips the run ids they hold and only computes the rest.
``DIR/results.parquet`` is the merged table, one row per run, ordered by run index.
``DIR/sweep.json`` describes the sweep, with the fingerprint of its plan: a folder is only
resumed by the same sweep (same base config, axes, repetitions, seed and analysis), since a
run's seed depends on the whole plan.

:meth:`ResultStore.open` checks all of that before any run starts: the folder can be
created and written, no other sweep is writing to it (an advisory lock on ``DIR/.lock``,
released by the kernel even when the process is killed), and it holds this sweep or
nothing. It then removes the temporaries a killed sweep left behind.
"""

from __future__ import annotations

import json
import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import pandas as pd

from platoonlab.errors import InputError

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no advisory lock
    fcntl = None  # type: ignore[assignment]

SWEEP_FILE = "sweep.json"
LOCK_FILE = ".lock"
TEMPORARIES = {".": (".*.tmp", ".*.tmp.png"), "parts": (".*.tmp",), "trajectories": (".*.tmp",)}
"""Sub-folder -> patterns of the temporaries written there (results, parts, trajectories,
figures); any left when a sweep starts are from a killed one."""


class ResultStore:
    """The results folder of one sweep."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.parts = root / "parts"

    @contextmanager
    def open(self, description: Mapping[str, Any]) -> Iterator[ResultStore]:
        """Check, lock and prepare the folder for the sweep ``description`` (its sweep.json,
        with a ``fingerprint``); the lock is held for the ``with`` block."""
        self._create()
        self._check_foreign()
        lock = self._lock()
        try:
            self._check_fingerprint(description)
            self._remove_temporaries()
            self.parts.mkdir(exist_ok=True)
            _write_json(self.root / SWEEP_FILE, description)
            yield self
        finally:
            lock.close()

    def _create(self) -> None:
        if self.root.exists() and not self.root.is_dir():
            raise InputError(f"-o: {self.root} exists and is not a folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise InputError(f"-o: cannot create {self.root}: {exc.strerror or exc}") from None

    def _check_foreign(self) -> None:
        """Refuse a folder that holds files but no sweep (before writing anything there)."""
        if (self.root / SWEEP_FILE).is_file():
            return
        ours = {LOCK_FILE, self.parts.name}
        if any(p.name not in ours for p in self.root.iterdir()) or self._part_files():
            raise InputError(
                f"-o: {self.root} is not empty and holds no sweep (no {SWEEP_FILE});"
                " choose an empty or new folder"
            )

    def _lock(self) -> IO[bytes]:
        try:
            handle = (self.root / LOCK_FILE).open("ab")
        except OSError as exc:
            raise InputError(f"-o: cannot write to {self.root}: {exc.strerror or exc}") from None
        if fcntl is not None:
            try:
                fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                handle.close()
                raise InputError(
                    f"-o: another sweep is writing to {self.root}; wait for it or choose"
                    " another folder"
                ) from None
        return handle

    def _check_fingerprint(self, description: Mapping[str, Any]) -> None:
        path = self.root / SWEEP_FILE
        if not path.is_file():
            return
        try:
            stored = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: unreadable ({exc}); delete it to rerun") from None
        theirs = stored.get("fingerprint") if isinstance(stored, dict) else None
        if theirs is not None and theirs != description["fingerprint"]:
            raise InputError(
                f"-o: {self.root} holds the results of another sweep (the base config,"
                " axes, repetitions, seed or analysis differ); choose another folder"
                " or delete it"
            )

    def _remove_temporaries(self) -> None:
        for sub, patterns in TEMPORARIES.items():
            folder = self.root / sub
            if folder.is_dir():
                for pattern in patterns:
                    for stale in folder.glob(pattern):
                        stale.unlink(missing_ok=True)

    def _part_files(self) -> list[Path]:
        return sorted(self.parts.glob("part-*.parquet")) if self.parts.is_dir() else []

    def done_ids(self) -> set[str]:
        """Run ids already stored (from finished parts)."""
        ids: set[str] = set()
        for f in self._part_files():
            try:
                ids.update(pd.read_parquet(f, columns=["run_id"])["run_id"].tolist())
            except (OSError, ValueError) as exc:
                raise InputError(f"{f}: unreadable sweep part ({exc}); delete it to rerun") from exc
        return ids

    def write_part(self, rows: Iterable[Mapping[str, Any]]) -> Path:
        """Store one finished chunk atomically."""
        frame = pd.DataFrame(list(rows))
        name = f"part-{uuid.uuid4().hex}.parquet"
        final = self.parts / name
        with _temporary(self.parts / f".{name}.tmp") as tmp:
            frame.to_parquet(tmp, index=False)
            tmp.replace(final)
        return final

    def merge(self) -> pd.DataFrame:
        """Merge every part into ``results.parquet`` (atomically) and return the table."""
        files = self._part_files()
        if not files:
            frame = pd.DataFrame()
        else:
            frame = pd.concat([pd.read_parquet(f) for f in files], ignore_index=True)
            frame = frame.drop_duplicates("run_id", keep="last").sort_values("run_index")
            frame = frame.reset_index(drop=True)
        with _temporary(self.root / ".results.parquet.tmp") as tmp:
            frame.to_parquet(tmp, index=False)
            tmp.replace(self.root / "results.parquet")
        return frame


@contextmanager
def _temporary(tmp: Path) -> Iterator[Path]:
    """``tmp``, removed if the ``with`` block fails (Ctrl-C included) before renaming it."""
    try:
        yield tmp
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_json(path: Path, data: Any) -> None:
    with _temporary(path.with_name(f".{path.name}.tmp")) as tmp:
        tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
        tmp.replace(path)
