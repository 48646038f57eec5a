"""``platoonlab sweep`` as a user runs it (subprocess): every bad input is one line on stderr
and exit 2 before any run starts, nothing is written, no process is left; Ctrl-C is one line
and exit 130 and keeps the finished runs, which the same command resumes; a SIGKILL takes
the workers with it."""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import psutil
import pytest

ROOT = Path(__file__).resolve().parents[2]
DEADLINE = 120.0  # [s] generous bound for whatever the tests wait for (a loaded machine)


class Cli:
    """``python -m platoonlab`` in a subprocess whose descendants carry a tag in their
    environment, so that any survivor can be found. It leads its own process group, as a
    shell's foreground job does, so that :meth:`interrupt` is a terminal's Ctrl-C."""

    def __init__(self, argv: Sequence[str], cwd: Path) -> None:
        self.tag = uuid.uuid4().hex
        env = dict(os.environ, PLATOONLAB_TEST_TAG=self.tag, PYTHONPATH=str(ROOT / "src"))
        self.proc = subprocess.Popen(
            [sys.executable, "-m", "platoonlab", *argv],
            cwd=cwd,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,
        )

    def interrupt(self) -> None:
        """Ctrl-C: SIGINT to the whole process group (the workers get it too)."""
        os.killpg(self.proc.pid, signal.SIGINT)

    def finish(self) -> tuple[int, str, str]:
        out, err = self.proc.communicate(timeout=DEADLINE * 5)
        return self.proc.returncode, out, err

    def tagged(self) -> list[psutil.Process]:
        """Live processes started by this command (the command itself included)."""
        found = []
        for p in psutil.process_iter():
            try:
                if p.environ().get("PLATOONLAB_TEST_TAG") == self.tag and (
                    p.status() != psutil.STATUS_ZOMBIE
                ):
                    found.append(p)
            except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
                continue
        return found

    def wait_until_alone(self) -> None:
        """Poll until no process of this command is left; fail after :data:`DEADLINE`."""
        end = time.monotonic() + DEADLINE
        while (left := self.tagged()) and time.monotonic() < end:
            time.sleep(0.1)
        assert not left, f"processes left behind: {[p.cmdline() for p in left]}"


def one_line(err: str) -> str:
    """The single non-empty stderr line, asserting there is exactly one and no traceback."""
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("platoonlab: "), err
    return lines[0]


@pytest.fixture
def base(tmp_path: Path) -> Path:
    """The paper's platoon (table two_pf_parameters), shortened to 6 s."""
    text = (ROOT / "examples" / "paper_tpf.toml").read_text(encoding="utf-8")
    text = text.replace("duration = 60.0", "duration = 6.0").replace("start = 5.0", "start = 0.5")
    path = tmp_path / "base.toml"
    path.write_text(text, encoding="utf-8")
    return path


def sweep_file(tmp_path: Path, body: str) -> Path:
    path = tmp_path / "sweep.toml"
    path.write_text(f'base = "base.toml"\n{body}', encoding="utf-8")
    return path


def refused(tmp_path: Path, argv: Sequence[str]) -> str:
    cli = Cli(["sweep", *argv, "--no-progress"], tmp_path)
    code, out, err = cli.finish()
    assert code == 2, (out, err)
    cli.wait_until_alone()
    return one_line(err)


AXES = '[axes]\n"comms.loss" = [0.0, 0.2]\n'


@pytest.mark.parametrize(
    ("body", "message"),
    [
        (
            "repetitions = 100000000\n" + AXES,
            "the sweep plans 200000000 runs (2 points [2] x 100000000 repetitions); at most"
            " 1000000",
        ),
        (
            '[axes]\n"controller.kp" = { start = 0.1, stop = 0.5, num = 100000 }\n'
            '"controller.kv" = { start = 0.1, stop = 0.5, num = 100000 }\n',
            "the sweep plans 10000000000 runs",
        ),
        ("repetitions = 1e8\n" + AXES, "repetitions: "),
        ('repetitions = "3"\n' + AXES, "repetitions: "),
        ("seed = true\n" + AXES, "seed: "),
        ("[axes]\n", "axes: a sweep needs at least one axis"),
        ("axes = 5\n", "axes: "),
        ('[axes]\n"comms.loss" = [0.0, inf]\n', "axes.comms.loss"),
        ('[axes]\n"comms.loss" = [nan]\n', "axes.comms.loss"),
        ('[axes]\n"controller.kp" = { start = 0.1, stop = inf, num = 3 }\n', "stop"),
        ('[axes]\n"controller.kp" = { start = nan, stop = 1.0, num = 3 }\n', "start"),
        ('[axes]\n"controller.kp" = { start = "a", stop = 1.0, num = 3 }\n', "axes.controller.kp"),
        (
            '[axes]\n"controller.kp" = { start = -1e308, stop = 1e308, num = 3 }\n',
            "axes.controller.kp: the values overflow",
        ),
        (
            '[axes]\n"comms.delay" = { dist = "uniform", low = 0.0, high = inf, samples = 3 }\n',
            "high",
        ),
        (
            AXES + '[plot]\nmetric = "max_spacing_error"\nx = "comms.loss"\n',
            "plot.metric: no metric 'max_spacing_error' (known: max_abs_spacing_error,",
        ),
        (
            AXES + '[plot]\nmetric = "string_stable"\nx = "comms.loss"\n',
            "plot.metric: 'string_stable' needs analysis = true",
        ),
        (AXES + '[plot]\nmetric = "min_gap"\nx = "comms.delay"\n', "is not an axis"),
    ],
    ids=[
        "repetitions-1e8",
        "huge-grid",
        "repetitions-float",
        "repetitions-string",
        "seed-bool",
        "no-axis",
        "axes-not-table",
        "list-inf",
        "list-nan",
        "grid-inf",
        "grid-nan",
        "grid-string",
        "grid-overflow",
        "random-inf",
        "plot-unknown-metric",
        "plot-analysis-metric",
        "plot-unknown-axis",
    ],
)
def test_bad_sweep_file_is_one_line_before_any_run(
    tmp_path: Path, base: Path, body: str, message: str
) -> None:
    out = tmp_path / "out"
    line = refused(tmp_path, [str(sweep_file(tmp_path, body)), "-o", str(out)])
    assert message in line
    assert not out.exists()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--chunk", "0"], "--chunk: must be >= 1, got 0"),
        (["--workers", "0"], "--workers: must be >= 1, got 0"),
        (["--executor", "threads"], "--executor: unknown executor 'threads'"),
    ],
)
def test_bad_options(tmp_path: Path, base: Path, options: list[str], message: str) -> None:
    out = tmp_path / "out"
    line = refused(tmp_path, [str(sweep_file(tmp_path, AXES)), "-o", str(out), *options])
    assert message in line
    assert not out.exists()


def test_results_folder_that_cannot_be_used(tmp_path: Path, base: Path) -> None:
    spec = str(sweep_file(tmp_path, AXES))
    a_file = tmp_path / "a_file"
    a_file.write_text("keep me", encoding="utf-8")
    assert "exists and is not a folder" in refused(tmp_path, [spec, "-o", str(a_file)])
    assert a_file.read_text(encoding="utf-8") == "keep me"
    under = a_file / "out"
    assert f"cannot create {under}" in refused(tmp_path, [spec, "-o", str(under)])
    # /proc refuses new entries, even to root (permission bits would not).
    assert "cannot create /proc/" in refused(tmp_path, [spec, "-o", "/proc/platoonlab-out"])
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("x", encoding="utf-8")
    assert "is not empty and holds no sweep" in refused(tmp_path, [spec, "-o", str(other)])
    assert sorted(p.name for p in other.iterdir()) == ["notes.txt"]


def test_folder_locked_by_another_sweep(tmp_path: Path, base: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    with (out / ".lock").open("ab") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        line = refused(tmp_path, [str(sweep_file(tmp_path, AXES)), "-o", str(out)])
    assert "another sweep is writing to" in line


def _sweep_argv(spec: Path, out: Path, *extra: str) -> list[str]:
    return ["sweep", str(spec), "-o", str(out), "--no-progress", *extra]


def test_folder_of_another_sweep_is_not_resumed(tmp_path: Path, base: Path) -> None:
    out = tmp_path / "out"
    spec = sweep_file(tmp_path, "seed = 1\n" + AXES)
    code, _, err = Cli(_sweep_argv(spec, out, "--executor", "serial"), tmp_path).finish()
    assert code == 0, err
    before = sorted(p.name for p in (out / "parts").iterdir())
    changed = sweep_file(tmp_path, "seed = 2\n" + AXES)
    line = refused(tmp_path, [str(changed), "-o", str(out)])
    assert "holds the results of another sweep" in line
    assert sorted(p.name for p in (out / "parts").iterdir()) == before


BODY = """
repetitions = 10
seed = 5
[axes]
"comms.loss" = [0.0, 0.1, 0.2, 0.3]
"controller.kp" = { start = 0.1, stop = 0.2, num = 3 }
"""


def _wait_for_parts(out: Path, cli: Cli, count: int = 1) -> None:
    end = time.monotonic() + DEADLINE
    while time.monotonic() < end and cli.proc.poll() is None:
        if len(list((out / "parts").glob("part-*.parquet"))) >= count:
            return
        time.sleep(0.05)
    pytest.fail(f"no finished chunk appeared (exit status {cli.proc.poll()})")


@pytest.mark.slow
def test_ctrl_c_keeps_finished_runs_and_the_same_command_resumes(
    tmp_path: Path, base: Path
) -> None:
    spec = sweep_file(tmp_path, BODY)
    out = tmp_path / "out"
    argv = _sweep_argv(spec, out, "--workers", "2", "--chunk", "4")
    cli = Cli(argv, tmp_path)
    _wait_for_parts(out, cli)
    cli.interrupt()
    code, _, err = cli.finish()
    assert code == 130, err
    line = one_line(err)
    assert line.startswith("platoonlab: interrupted: ")
    assert "runs are stored in" in line
    cli.wait_until_alone()
    kept = len(pd.concat([pd.read_parquet(f) for f in (out / "parts").glob("part-*.parquet")]))
    assert 0 < kept < 120
    assert not list(out.rglob(".*.tmp"))

    code, printed, err = Cli(argv, tmp_path).finish()
    assert code == 0, err
    assert f"120 runs in {out / 'results.parquet'} ({120 - kept} computed, {kept} already" in (
        printed
    )
    full = tmp_path / "full"
    code, _, err = Cli(_sweep_argv(spec, full, "--executor", "serial"), tmp_path).finish()
    assert code == 0, err
    resumed = pd.read_parquet(out / "results.parquet")
    straight = pd.read_parquet(full / "results.parquet")
    pd.testing.assert_frame_equal(resumed, straight)


@pytest.mark.slow
def test_ctrl_c_while_the_workers_start_is_one_line(tmp_path: Path, base: Path) -> None:
    spec = sweep_file(tmp_path, BODY)
    for k in range(3):
        cli = Cli(_sweep_argv(spec, tmp_path / f"out{k}", "--workers", "2"), tmp_path)
        # Until the workers exist, then at once or a little later (still importing).
        end = time.monotonic() + DEADLINE
        while len(psutil.Process(cli.proc.pid).children()) < 2 and time.monotonic() < end:
            time.sleep(0.01)
        time.sleep(0.5 * k)
        cli.interrupt()
        code, out, err = cli.finish()
        assert code == 130, (out, err)
        assert one_line(err).startswith("platoonlab: interrupted")
        cli.wait_until_alone()


@pytest.mark.slow
def test_sigkill_takes_the_workers_and_the_resource_tracker_along(
    tmp_path: Path, base: Path
) -> None:
    spec = sweep_file(tmp_path, BODY)
    out = tmp_path / "out"
    cli = Cli(_sweep_argv(spec, out, "--workers", "2", "--chunk", "4"), tmp_path)
    _wait_for_parts(out, cli)
    children = psutil.Process(cli.proc.pid).children(recursive=True)
    assert len(children) >= 2  # the workers (and multiprocessing's resource tracker)
    cli.proc.kill()
    # The orphans hold the pipes: wait for the processes, not for the pipes to close.
    cli.proc.wait(timeout=DEADLINE)
    cli.wait_until_alone()
    assert cli.finish()[0] == -signal.SIGKILL
    # The folder is usable again: the lock died with the sweep, the temporaries are cleaned.
    resume = _sweep_argv(spec, out, "--workers", "2", "--chunk", "4")
    code, _, err = Cli(resume, tmp_path).finish()
    assert code == 0, err
    assert not list(out.rglob(".*.tmp"))
    assert len(pd.read_parquet(out / "results.parquet")) == 120
