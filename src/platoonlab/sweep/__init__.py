"""Sweeps: grids, lists, random samples and Monte-Carlo repetitions over dotted config paths,
run on local processes or a Dask cluster, stored resumably in Parquet."""

from platoonlab.sweep.executors import EXECUTORS, make_executor
from platoonlab.sweep.plan import Run, RunPlan
from platoonlab.sweep.run import SweepResult, run_sweep
from platoonlab.sweep.spec import MAX_RUNS, SweepSpec, load_sweep, parse_sweep

__all__ = [
    "EXECUTORS",
    "MAX_RUNS",
    "Run",
    "RunPlan",
    "SweepResult",
    "SweepSpec",
    "load_sweep",
    "make_executor",
    "parse_sweep",
    "run_sweep",
]
