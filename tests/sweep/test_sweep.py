"""Sweeps: planning, identical results on every executor, resume after an interrupt, errors."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

from platoonlab.errors import ConfigError, InputError
from platoonlab.sweep import MAX_RUNS, load_sweep, make_executor, parse_sweep, run_sweep
from platoonlab.sweep.evaluate import metric_columns

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def base(tmp_path: Path) -> Path:
    """The paper's platoon (table two_pf_parameters), shortened to 6 s, with 10 Hz beacons."""
    text = (ROOT / "examples" / "paper_tpf.toml").read_text()
    text = text.replace("duration = 60.0", "duration = 6.0").replace("start = 5.0", "start = 0.5")
    text = text.replace("delay = 0.05          # s", "delay = 0.05\nrate = 10.0")
    path = tmp_path / "base.toml"
    path.write_text(text)
    return path


def sweep_file(tmp_path: Path, body: str, base: Path) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "{base.name}"\n{body}')
    return path


BODY = """
repetitions = 3
seed = 11
[axes]
"comms.loss" = [0.0, 0.3]
"controller.kp" = { start = 0.1, stop = 0.2, num = 2 }
"""


def test_plan(tmp_path: Path, base: Path) -> None:
    spec = load_sweep(sweep_file(tmp_path, BODY, base))
    assert len(spec.runs) == 2 * 2 * 3
    assert spec.axes["controller.kp"] == [0.1, 0.2]
    assert len({r.run_id for r in spec.runs}) == 12
    assert len({r.seed for r in spec.runs}) == 12
    again = load_sweep(sweep_file(tmp_path, BODY, base))
    assert [r.run_id for r in again.runs] == [r.run_id for r in spec.runs]
    assert [r.seed for r in again.runs] == [r.seed for r in spec.runs]
    cfg = spec.config_for(spec.runs[-1])
    assert cfg.comms.loss == 0.3
    assert cfg.gain("kp") == (0.2,) * 4


def test_random_axes_are_drawn_jointly_and_reproducibly(tmp_path: Path, base: Path) -> None:
    body = """
[axes]
"comms.delay" = { dist = "uniform", low = 0.0, high = 0.2, samples = 5 }
"spacing.headway" = { dist = "loguniform", low = 0.5, high = 2.0, samples = 5 }
"comms.loss" = [0.0, 0.1]
"""
    spec = load_sweep(sweep_file(tmp_path, body, base))
    assert len(spec.runs) == 10
    delays = spec.axes["comms.delay"]
    assert all(0.0 <= d <= 0.2 for d in delays)
    assert spec.axes == load_sweep(sweep_file(tmp_path, body, base)).axes


def _table(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.sort_values("run_index").reset_index(drop=True)


def test_executors_agree_and_loss_matters(tmp_path: Path, base: Path) -> None:
    spec = load_sweep(sweep_file(tmp_path, BODY, base))
    serial = run_sweep(spec, tmp_path / "serial", make_executor("serial"), chunk_size=5)
    local = run_sweep(spec, tmp_path / "local", make_executor("local", workers=2), chunk_size=5)
    dask = run_sweep(spec, tmp_path / "dask", make_executor("dask", workers=2), chunk_size=5)
    a, b, c = _table(serial.frame), _table(local.frame), _table(dask.frame)
    assert len(a) == 12
    assert a["error"].isna().all()
    pd.testing.assert_frame_equal(a, b)
    pd.testing.assert_frame_equal(a, c)
    # Repetitions of a lossless point are identical; of a lossy point they differ (seeds).
    lossless = a[(a["comms.loss"] == 0.0) & (a["controller.kp"] == 0.1)]
    lossy = a[(a["comms.loss"] == 0.3) & (a["controller.kp"] == 0.1)]
    assert lossless["max_abs_spacing_error"].nunique() == 1
    assert lossy["max_abs_spacing_error"].nunique() == 3


def test_resume_after_interrupt(tmp_path: Path, base: Path) -> None:
    spec = load_sweep(sweep_file(tmp_path, BODY, base))
    out = tmp_path / "resumed"
    calls = []

    def interrupt(done: int, total: int) -> None:
        calls.append(done)
        if done >= 4:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, make_executor("serial"), chunk_size=4, progress=interrupt)
    parts = list((out / "parts").glob("part-*.parquet"))
    assert len(parts) == 1
    again = run_sweep(spec, out, make_executor("serial"), chunk_size=4)
    assert (again.computed, again.skipped) == (8, 4)
    full = run_sweep(spec, tmp_path / "full", make_executor("serial"), chunk_size=4)
    pd.testing.assert_frame_equal(_table(again.frame), _table(full.frame))
    assert pd.read_parquet(out / "results.parquet").shape[0] == 12


def test_invalid_point_is_a_row_not_a_crash(tmp_path: Path, base: Path) -> None:
    body = '[axes]\n"controller.kp" = [0.1, -0.1]\n'
    spec = load_sweep(sweep_file(tmp_path, body, base))
    result = run_sweep(spec, tmp_path / "o", make_executor("serial"))
    errors = _table(result.frame)["error"].tolist()
    assert pd.isna(errors[0])
    assert errors[1] == "controller.kp: must be > 0, got -0.1"


def test_analysis_columns(tmp_path: Path, base: Path) -> None:
    body = 'analysis = true\n[axes]\n"spacing.headway" = [0.78, 2.0]\n'
    spec = load_sweep(sweep_file(tmp_path, body, base))
    frame = _table(run_sweep(spec, tmp_path / "o", make_executor("serial")).frame)
    assert set(frame.columns) >= {"string_stable", "internally_stable", "delay_margin"}
    assert frame["internally_stable"].all()
    assert np.isfinite(frame["hinf_max"]).all()


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('[axes]\n"controller.kpp" = [0.1]\n', r"^axes\.controller\.kpp: unknown config path$"),
        ('[axes]\n"simm.dt" = [0.1]\n', r"^axes\.simm\.dt: unknown config path$"),
        ('[axes]\n"comms.loss" = []\n', r"^axes\.comms\.loss: the axis is empty$"),
        ("[axes]\n", r"^axes: a sweep needs at least one axis$"),
        ('repetitions = 0\n[axes]\n"comms.loss" = [0.1]\n', r"^repetitions: must be >= 1"),
        ('[axes]\n"comms.loss" = [0.1, 0.1]\n', r"repeats a point"),
        ('[axes]\n"comms.loss" = [1.5]\n', r"^axes\.comms\.loss: comms\.loss: must be < 1"),
    ],
)
def test_bad_sweep_files(tmp_path: Path, base: Path, body: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        load_sweep(sweep_file(tmp_path, body, base))


def test_missing_base(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"^base: .*no such config file"):
        parse_sweep({"base": "nope.toml", "axes": {"comms.loss": [0.1]}}, source=tmp_path / "s")


def test_cli(tmp_path: Path, base: Path) -> None:
    body = (
        BODY + '[plot]\nmetric = "max_abs_spacing_error"\nx = "comms.loss"\ny = "controller.kp"\n'
    )
    path = sweep_file(tmp_path, body, base)
    out = tmp_path / "cli"
    cmd = [
        sys.executable,
        "-m",
        "platoonlab",
        "sweep",
        str(path),
        "-o",
        str(out),
        "--executor",
        "serial",
        "--no-progress",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert proc.returncode == 0, proc.stderr
    assert "12 runs" in proc.stdout
    assert (out / "max_abs_spacing_error.png").stat().st_size > 5_000
    proc = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert "0 computed, 12 already there" in proc.stdout
    bad = sweep_file(tmp_path, '[axes]\n"comms.losss" = [0.1]\n', base)
    proc = subprocess.run(
        [sys.executable, "-m", "platoonlab", "sweep", str(bad)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "platoonlab: axes.comms.losss: unknown config path"


def test_plan_is_lazy_and_indexable(tmp_path: Path, base: Path) -> None:
    body = """
repetitions = 3
[axes]
"comms.loss" = [0.0, 0.1]
"controller.kp" = { start = 0.1, stop = 0.3, num = 3 }
"comms.delay" = { dist = "uniform", low = 0.0, high = 0.2, samples = 2 }
"""
    spec = load_sweep(sweep_file(tmp_path, body, base))
    runs = list(spec.runs)
    assert len(runs) == len(spec.runs) == 2 * 3 * 2 * 3
    assert [spec.runs[k] for k in range(len(runs))] == runs
    assert spec.runs[-1] == runs[-1]
    assert spec.runs[2:5] == runs[2:5]
    # The last grid axis varies fastest, then the random samples, then the repetitions.
    assert [r.values["controller.kp"] for r in runs[:3]] == [0.1] * 3
    assert runs[6].values["controller.kp"] == 0.2
    assert [r.repetition for r in runs[:4]] == [0, 1, 2, 0]
    # Run ids are the hash of the values and repetition (stable across versions: resumable).
    r = runs[7]
    text = json.dumps({"values": r.values, "repetition": r.repetition}, sort_keys=True)
    assert r.run_id == hashlib.sha256(text.encode()).hexdigest()[:16]
    assert len({r.run_id for r in runs}) == len(runs)


def test_a_million_runs_are_planned_at_once_and_more_are_refused(
    tmp_path: Path, base: Path
) -> None:
    body = f'repetitions = {MAX_RUNS // 2}\n[axes]\n"comms.loss" = [0.0, 0.1]\n'
    spec = load_sweep(sweep_file(tmp_path, body, base))
    assert len(spec.runs) == MAX_RUNS
    assert spec.runs[MAX_RUNS - 1].repetition == MAX_RUNS // 2 - 1
    body = f'repetitions = {MAX_RUNS}\n[axes]\n"comms.loss" = [0.0, 0.1]\n'
    with pytest.raises(ConfigError, match=rf"^the sweep plans {2 * MAX_RUNS} runs"):
        load_sweep(sweep_file(tmp_path, body, base))


def test_metric_columns_are_the_columns_of_a_row(tmp_path: Path, base: Path) -> None:
    body = 'analysis = true\n[axes]\n"comms.loss" = [0.0]\n'
    spec = load_sweep(sweep_file(tmp_path, body, base))
    frame = run_sweep(spec, tmp_path / "o", make_executor("serial")).frame
    head = {"run_id", "run_index", "repetition", "seed", "comms.loss", "error"}
    assert set(frame.columns) == head | set(metric_columns(spec.base.n, analysis=True))


def test_stale_temporaries_are_removed_and_the_plan_must_match(tmp_path: Path, base: Path) -> None:
    spec = load_sweep(sweep_file(tmp_path, BODY, base))
    out = tmp_path / "o"
    run_sweep(spec, out, make_executor("serial"), chunk_size=6)
    stale = [out / ".results.parquet.tmp", out / "parts" / ".part-x.parquet.tmp"]
    for path in stale:
        path.write_text("half written by a killed sweep")
    again = run_sweep(spec, out, make_executor("serial"))
    assert (again.computed, again.skipped) == (0, 12)
    assert not any(path.exists() for path in stale)
    other = load_sweep(sweep_file(tmp_path, BODY.replace("seed = 11", "seed = 12"), base))
    with pytest.raises(InputError, match="holds the results of another sweep"):
        run_sweep(other, out, make_executor("serial"))


def _until_gone(pid: int) -> None:
    end = time.monotonic() + 60.0
    while time.monotonic() < end:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return
        except psutil.NoSuchProcess:
            return
        time.sleep(0.05)
    psutil.Process(pid).kill()
    pytest.fail(f"process {pid} outlived its parent")


WORKER = (
    "import os, sys, time\n"
    "from platoonlab.sweep.workers import {fn}\n"
    "{fn}({arg})\n"
    "print(os.getpid(), flush=True)\n"
    "time.sleep(600)\n"
)
PARENT = (
    "import os, subprocess, sys\n"
    "child = subprocess.Popen(\n"
    "    [sys.executable, '-c', sys.argv[1]], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL\n"
    ")\n"
    "print(child.stdout.readline().decode().strip(), flush=True)\n"
    "os._exit(0)\n"
)


@pytest.mark.parametrize(
    ("fn", "arg"),
    [("init_worker", "os.getppid()"), ("watch_parent", "os.getppid(), 0.05")],
    ids=["prctl", "getppid-poll"],
)
def test_worker_dies_with_its_parent(fn: str, arg: str) -> None:
    """The kernel's parent-death signal (Linux), and the getppid poll used elsewhere."""
    code = WORKER.format(fn=fn, arg=arg)
    parent = subprocess.run(
        [sys.executable, "-c", PARENT, code],
        check=True,
        capture_output=True,
        text=True,
        timeout=120,
    )
    _until_gone(int(parent.stdout.strip()))


def test_worker_ignores_sigint() -> None:
    code = (
        "import os, signal, time\n"
        "from platoonlab.sweep.workers import init_worker\n"
        "init_worker(os.getppid())\n"
        "os.kill(os.getpid(), signal.SIGINT)\n"
        "time.sleep(0.2)\n"
        "print('alive')\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=120
    )
    assert (proc.returncode, proc.stdout, proc.stderr) == (0, "alive\n", "")
