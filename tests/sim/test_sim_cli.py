"""``platoonlab simulate``: outputs, and bad inputs that give one line, exit 2, no files."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest
from simcases import PAPER

from platoonlab.cli import main

EXAMPLES = PAPER.parent


def test_simulate_writes_trajectory_summary_and_figures(tmp_path: Path, capsys: object) -> None:
    out = tmp_path / "out"
    assert main(["simulate", str(PAPER), "-o", str(out)]) == 0
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "distance_travelled.png",
        "leader_input_command.png",
        "spacing_error.png",
        "states.png",
        "summary.json",
        "trajectory.parquet",
    ]
    frame = pd.read_parquet(out / "trajectory.parquet")
    assert list(frame.columns)[:8] == ["t", "vehicle", "p", "v", "a", "u", "gap", "spacing_error"]
    assert frame.loc[frame.vehicle == 0, "gap"].isna().all()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["controller"]["kp"] == 0.1
    assert len(summary["vehicles"]) == 4
    assert set(summary["string_amplification"]) == {"l2", "linf"}
    printed = capsys.readouterr().out  # type: ignore[attr-defined]
    assert "summary.json" in printed
    assert "max|e|" in printed


def test_simulate_csv_format(tmp_path: Path) -> None:
    assert main(["simulate", str(PAPER), "-o", str(tmp_path), "--format", "csv", "--no-plots"]) == 0
    frame = pd.read_csv(tmp_path / "trajectory.csv")
    assert {"t", "vehicle", "spacing_error", "mode"} <= set(frame.columns)


def test_user_controller_example_runs_without_touching_the_engine(tmp_path: Path) -> None:
    assert (
        main(
            [
                "simulate",
                str(EXAMPLES / "custom_controller.toml"),
                "-o",
                str(tmp_path),
                "--no-plots",
            ]
        )
        == 0
    )
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["collisions"] == []
    assert summary["vehicles"][3]["max_abs_spacing_error"] < 0.2


def _variant(tmp_path: Path, old: str, new: str) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


TRAJ = (
    '[[leader.segments]]\nkind = "trajectory"\nfile = "{file}"\n\n'
    '[[leader.segments]]\nkind = "step"'
)


@pytest.mark.parametrize(
    ("old", "new", "csv", "message"),
    [
        (
            '[[leader.segments]]\nkind = "step"',
            TRAJ.format(file="missing.csv"),
            None,
            "no such file",
        ),
        (
            '[[leader.segments]]\nkind = "step"',
            TRAJ.format(file="lead.csv"),
            "t,a\n0,x\n",
            "must be numbers",
        ),
        (
            '[[leader.segments]]\nkind = "step"',
            TRAJ.format(file="lead.csv"),
            "time,acc\n0,1\n",
            "needs a column 't'",
        ),
        (
            '[[leader.segments]]\nkind = "step"',
            TRAJ.format(file="lead.csv"),
            "t,a\n1,0\n0,1\n",
            "must increase",
        ),
        (
            'kind = "linear"',
            'kind = "linear"\nrate = 500.0',
            None,
            "controller.rate: must be <= 1/sim.dt",
        ),
        ("delay = 0.05", "delay = -0.05", None, "comms.delay: must be >= 0"),
    ],
    ids=["missing-csv", "malformed-csv", "csv-columns", "csv-order", "rate", "negative-delay"],
)
def test_bad_inputs_give_one_line_exit_2_and_no_output(
    tmp_path: Path, capsys: object, old: str, new: str, csv: str | None, message: str
) -> None:
    cfg = _variant(tmp_path, old, new)
    if csv is not None:
        (tmp_path / "lead.csv").write_text(csv, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["simulate", str(cfg), "-o", str(out)]) == 2
    err = capsys.readouterr().err  # type: ignore[attr-defined]
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("platoonlab: ")
    assert message in lines[0]
    assert not out.exists()


def test_existing_output_dir_keeps_only_complete_files(tmp_path: Path) -> None:
    (tmp_path / "keep.txt").write_text("x")
    assert main(["simulate", str(PAPER), "-o", str(tmp_path), "--no-plots"]) == 0
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_temporaries_of_a_killed_run_are_removed_by_the_next(tmp_path: Path) -> None:
    # A SIGKILLed writer leaves `.NAME.PID-XXXXXXXX.tmp` behind; a live writer's stay.
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    stale = tmp_path / f".trajectory.parquet.{gone.pid}-0123abcd.tmp"
    live = tmp_path / f".summary.json.{os.getpid()}-0123abcd.tmp"
    stale.write_text("half", encoding="utf-8")
    live.write_text("in progress", encoding="utf-8")
    assert main(["simulate", str(PAPER), "-o", str(tmp_path), "--no-plots"]) == 0
    assert not stale.exists()
    assert live.exists()
    assert sorted(p.name for p in tmp_path.iterdir() if not p.name.startswith(".")) == [
        "summary.json",
        "trajectory.parquet",
    ]


class Started:
    """Reads a child's stderr under ``python -X importtime``: :attr:`guarded` is set once
    :mod:`platoonlab.interrupt` is imported, the statement before the SIGINT guard is
    installed, so a test's "moment" counts from there and not from an interpreter start
    that a loaded machine can stretch to a second."""

    def __init__(self, proc: subprocess.Popen[str]) -> None:
        self.guarded = threading.Event()
        self.lines: list[str] = []
        assert proc.stderr is not None
        self._stream = proc.stderr
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for line in self._stream:
            if line.startswith("import time:"):
                if line.rstrip().endswith("| platoonlab.interrupt"):
                    self.guarded.set()
            else:
                self.lines.append(line)
        self.guarded.set()  # the stream ended (the process did)

    def err(self) -> str:
        self._thread.join(timeout=600)
        return "".join(self.lines)


def _interrupt_simulate(tmp_path: Path, delay: float, cache: Path) -> None:
    out = tmp_path / "out"
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), PYTHONPATH=str(EXAMPLES.parent / "src"))
    argv = ["-X", "importtime", "-m", "platoonlab", "simulate", str(PAPER), "-o", str(out)]
    proc = subprocess.Popen(
        [sys.executable, *argv],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    started = Started(proc)
    assert started.guarded.wait(timeout=600)
    time.sleep(delay)
    os.killpg(proc.pid, signal.SIGINT)  # a terminal's Ctrl-C
    proc.wait(timeout=600)
    err = started.err()
    files = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert not [f for f in files if f.endswith(".tmp")], files
    if proc.returncode == 0:
        return  # it finished before the signal came
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    # The engine's "compiling ... once" notice may come first: it is progress, not an error.
    lines = [
        line
        for line in err.splitlines()
        if line.strip() and not line.startswith("platoonlab: compiling")
    ]
    assert lines == ["platoonlab: interrupted"], err
    # Nothing half-written: all the outputs (interrupted while printing) or none.
    assert len(files) in (0, 6), files


@pytest.mark.slow
def test_ctrl_c_in_the_first_seconds_is_one_line_and_exit_130(tmp_path: Path) -> None:
    """SIGINT at random moments of a first run, counted from the SIGINT guard's install:
    while Python imports numba and the controllers, while the engine compiles (an empty
    Numba cache), while it runs."""
    seed = random.randrange(2**32)
    rng = random.Random(seed)
    delays = sorted(rng.uniform(0.0, 6.0) for _ in range(6))
    print(f"seed {seed}: SIGINT after {[round(d, 3) for d in delays]} s")
    for k, delay in enumerate(delays):
        cache = tmp_path / f"numba-{k}"
        cache.mkdir()
        _interrupt_simulate(tmp_path / f"run-{k}", delay, cache)
