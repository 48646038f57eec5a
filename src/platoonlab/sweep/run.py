"""Run a planned sweep on an executor, resumably, reporting progress to a callback."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import pandas as pd

from platoonlab.sweep.evaluate import evaluate_chunk
from platoonlab.sweep.executors import Executor
from platoonlab.sweep.plan import Run
from platoonlab.sweep.spec import SweepSpec
from platoonlab.sweep.store import ResultStore

if TYPE_CHECKING:
    from matplotlib.figure import Figure


@dataclass(frozen=True)
class SweepResult:
    """What a sweep produced: the table and where it is."""

    frame: pd.DataFrame
    path: Path
    computed: int
    skipped: int

    def plot(self, metric: str, x: str, y: str | None = None) -> Figure:
        """The mean of ``metric`` against the axis ``x`` (and ``y``: a heatmap), over the
        repetitions; nothing is written (:func:`platoonlab.plot.save`)."""
        from platoonlab.plot.sweep import plot_sweep

        return plot_sweep(self.frame, metric=metric, x=x, y=y)

    def figure_path(self, metric: str) -> Path:
        """Where ``platoonlab sweep`` saves the figure of ``metric``: beside the table."""
        return self.path.parent / f"{metric}.png"


def _chunks(runs: Iterable[Run], size: int) -> Iterator[list[Run]]:
    chunk: list[Run] = []
    for run in runs:
        chunk.append(run)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def run_sweep(
    spec: SweepSpec,
    out_dir: Path,
    executor: Executor,
    *,
    chunk_size: int = 64,
    keep_trajectories: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> SweepResult:
    """Compute every run of ``spec`` not yet in ``out_dir`` and merge the table.

    The folder is checked and locked before any run starts (:meth:`ResultStore.open`). On an
    exception, Ctrl-C included, the executor ends its workers and the finished chunks stay
    stored: the same call resumes the sweep.
    """
    store = ResultStore(out_dir)
    with store.open({**spec.to_dict(), "fingerprint": spec.fingerprint}):
        done = store.done_ids()
        total = len(spec.runs)
        skipped = 0

        def todo() -> Iterator[Run]:
            nonlocal skipped
            for r in spec.runs:
                if r.run_id in done:
                    skipped += 1
                else:
                    yield r

        base = spec.base.to_dict()
        source = str(spec.base.source) if spec.base.source is not None else None
        traj_dir = str(out_dir / "trajectories") if keep_trajectories else None
        # Made as the executor takes them: the first runs start at once, however many.
        payloads = (
            {
                "base": base,
                "source": source,
                "runs": [(r.run_id, r.index, r.values, r.repetition, r.seed) for r in chunk],
                "analysis": spec.analysis,
                "trajectories": traj_dir,
            }
            for chunk in _chunks(todo(), chunk_size)
        )
        finished = min(len(done), total)
        if progress:
            progress(finished, total)
        with executor as ex:
            for rows in ex.imap_unordered(evaluate_chunk, payloads):
                store.write_part(rows)
                finished += len(rows)
                if progress:
                    progress(finished, total)
        frame = store.merge()
    return SweepResult(
        frame=frame,
        path=out_dir / "results.parquet",
        computed=total - skipped,
        skipped=skipped,
    )
