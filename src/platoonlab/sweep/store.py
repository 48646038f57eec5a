"""Sweep results on disk: one Parquet part per finished chunk, merged at the end.

``DIR/parts/part-*.parquet`` are written atomically (temporary name, then rename) as chunks
finish, so an interrupted sweep (crash, Ctrl-C) loses at most the chunks in flight; a rerun
reads the parts, skips the run ids they hold and only computes the rest.
``DIR/results.parquet`` is the merged table, one row per run, ordered by run index.
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from platoonlab.errors import InputError


class ResultStore:
    """The results folder of one sweep."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.parts = root / "parts"

    def prepare(self) -> None:
        self.parts.mkdir(parents=True, exist_ok=True)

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
        tmp = self.parts / f".{name}.tmp"
        frame.to_parquet(tmp, index=False)
        final = self.parts / name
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
        tmp = self.root / ".results.parquet.tmp"
        frame.to_parquet(tmp, index=False)
        tmp.replace(self.root / "results.parquet")
        return frame
