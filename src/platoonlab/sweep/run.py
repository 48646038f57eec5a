"""Run a planned sweep on an executor, resumably, with a progress bar."""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from platoonlab.sweep.evaluate import evaluate_chunk
from platoonlab.sweep.executors import Executor
from platoonlab.sweep.spec import Run, SweepSpec
from platoonlab.sweep.store import ResultStore


@dataclass(frozen=True)
class SweepResult:
    """What a sweep produced: the table and where it is."""

    frame: pd.DataFrame
    path: Path
    computed: int
    skipped: int

    def plot(self, metric: str, x: str, y: str | None = None, path: Path | None = None) -> Path:
        from platoonlab.plot.sweep import plot_sweep

        target = path or self.path.parent / f"{metric}.png"
        return plot_sweep(self.frame, metric=metric, x=x, y=y, path=target)


def _chunks(runs: Sequence[Run], size: int) -> list[list[Run]]:
    return [list(runs[k : k + size]) for k in range(0, len(runs), size)]


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    executor: Executor,
    *,
    chunk_size: int = 64,
    keep_trajectories: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Compute every run of ``spec`` not yet in ``out_dir`` and merge the table."""
    store = ResultStore(out_dir)
    store.prepare()
    done = store.done_ids()
    todo = [r for r in spec.runs if r.run_id not in done]
    base = spec.base.to_dict()
    source = str(spec.base.source) if spec.base.source is not None else None
    traj_dir = str(out_dir / "trajectories") if keep_trajectories else None
    payloads = [
        {
            "base": base,
            "source": source,
            "runs": [(r.run_id, r.index, r.values, r.repetition, r.seed) for r in chunk],
            "analysis": spec.analysis,
            "trajectories": traj_dir,
        }
        for chunk in _chunks(todo, chunk_size)
    ]
    _write_json(out_dir / "sweep.json", spec.to_dict())
    finished = len(spec.runs) - len(todo)
    if progress:
        progress(finished, len(spec.runs))
    with executor as ex:
        for rows in ex.imap_unordered(evaluate_chunk, payloads):
            store.write_part(rows)
            finished += len(rows)
            if progress:
                progress(finished, len(spec.runs))
    frame = store.merge()
    return SweepResult(
        frame=frame, path=out_dir / "results.parquet", computed=len(todo), skipped=len(done)
    )


def _write_json(path: Path, data: Any) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(data, indent=2, default=str) + "\n", encoding="utf-8")
    tmp.replace(path)


def rich_progress() -> tuple[Callable[[int, int], None], Callable[[], None]]:
    """A progress callback drawing a bar on stderr, and the function that closes it."""
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    bar = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=Console(file=sys.stderr),
        transient=False,
    )
    task = bar.add_task("sweep", total=None)
    bar.start()

    def update(done: int, total: int) -> None:
        bar.update(task, completed=done, total=total)

    return update, bar.stop
