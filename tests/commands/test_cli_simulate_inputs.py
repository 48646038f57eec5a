"""``platoonlab simulate`` on bad input: refused before the run, nothing written (issue 12).

Seen on main before: ``duration = 1e6`` allocated 15.8 GB and died with a MemoryError
traceback, ``kp = inf`` exited 0 with NaN results, ``-o`` onto a file failed after the run.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_contract import (
    assert_one_line_error,
    example,
    files_under,
    run_in_process,
    run_process,
    with_value,
    write_config,
)

from platoonlab import bounds
from platoonlab.config import load_config
from platoonlab.errors import InputError
from platoonlab.io.results import atomic_dir
from platoonlab.sim.plan import BYTES_KEPT, memory_estimate

PAPER = "paper_tpf.toml"


def _simulate(tmp_path: Path, doc: dict[str, object], out: Path | None = None) -> tuple:
    config = write_config(tmp_path, doc)
    target = out if out is not None else tmp_path / "out"
    return run_in_process(["simulate", config, "-o", target, "--no-plots"]), target


@pytest.mark.timeout(120)
def test_a_million_seconds_is_refused_with_the_estimate(tmp_path: Path) -> None:
    doc = with_value(example(PAPER), "sim.duration", 1e6)
    run, out = _simulate(tmp_path, doc)
    message = assert_one_line_error(run, "sim.duration / sim.dt", "100000000 steps x 4 vehicles")
    assert "GB" in message
    assert "allowed" in message
    assert not out.exists()


@pytest.mark.timeout(120)
def test_the_memory_limit_can_be_set(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PLATOONLAB_MEMORY_LIMIT", "1e5")
    run, out = _simulate(tmp_path, example(PAPER))
    assert_one_line_error(run, "more than the 100.0 kB allowed")
    assert not out.exists()


@pytest.mark.timeout(120)
def test_a_long_delay_history_is_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PLATOONLAB_MEMORY_LIMIT", "1e8")
    doc = with_value(example(PAPER), "sim.dt", bounds.DT_MIN)
    doc = with_value(doc, "sim.duration", 0.01)
    doc = with_value(doc, "comms.delay", bounds.DELAY_MAX)
    run, _ = _simulate(tmp_path, doc)
    assert_one_line_error(run, "comms.delay / sim.dt: a delay history of 60000002 steps")


def test_memory_estimate_counts_vehicles_steps_and_fields() -> None:
    config = load_config(Path(__file__).parents[2] / "examples" / PAPER)
    est = memory_estimate(config)
    samples = round(config.sim.duration / config.sim.dt) + 1
    assert est.trajectories == samples * config.n * BYTES_KEPT
    assert memory_estimate(config, keep=False).trajectories == 0
    assert memory_estimate(config, runs=10).trajectories == 10 * est.trajectories
    assert est.total < bounds.memory_limit()


@pytest.mark.timeout(120)
def test_non_finite_gain_is_refused(tmp_path: Path) -> None:
    run, out = _simulate(tmp_path, with_value(example(PAPER), "controller.kp", float("inf")))
    assert_one_line_error(run, "controller.kp: must be finite, got inf")
    assert not out.exists()


@pytest.mark.timeout(120)
def test_output_onto_a_file_or_under_one(tmp_path: Path) -> None:
    blocker = tmp_path / "results"
    blocker.write_text("not a folder")
    run, _ = _simulate(tmp_path, example(PAPER), out=blocker)
    assert_one_line_error(run, "-o:", "exists and is not a folder")
    run, _ = _simulate(tmp_path, example(PAPER), out=blocker / "run1")
    assert_one_line_error(run, "-o: cannot write", "is not a folder")
    assert blocker.read_text() == "not a folder"
    assert files_under(tmp_path) == {Path("config.toml"), Path("results")}


@pytest.mark.timeout(120)
@pytest.mark.skipif(not Path("/sys").is_dir(), reason="needs a read-only /sys (Linux)")
def test_output_where_nobody_may_write(tmp_path: Path) -> None:
    run, _ = _simulate(tmp_path, example(PAPER), out=Path("/sys/platoonlab-out"))
    assert_one_line_error(run, "-o: cannot write /sys/platoonlab-out")


def _fail_writing(directory: Path, name: str) -> None:
    def write() -> None:
        with atomic_dir(directory) as out:
            out.path(name).write_text("half")
            raise RuntimeError("the writer failed")

    with pytest.raises(RuntimeError, match="the writer failed"):
        write()


def test_a_failed_write_leaves_nothing(tmp_path: Path) -> None:
    """Temporaries are removed, and so are the folders the failed write created."""
    _fail_writing(tmp_path / "a" / "b", "trajectory.csv")
    assert files_under(tmp_path) == set()
    existing = tmp_path / "kept"
    existing.mkdir()
    (existing / "old.json").write_text("{}")
    _fail_writing(existing, "old.json")
    assert files_under(tmp_path) == {Path("kept"), Path("kept/old.json")}
    assert (existing / "old.json").read_text() == "{}"


def test_atomic_dir_under_a_file_is_one_error(tmp_path: Path) -> None:
    blocker = tmp_path / "f"
    blocker.write_text("")
    with pytest.raises(InputError, match="cannot create the folder"), atomic_dir(blocker / "x"):
        pass


@pytest.mark.timeout(300)
def test_as_a_process(tmp_path: Path) -> None:
    config = write_config(tmp_path, with_value(example(PAPER), "sim.duration", 1e6))
    run = run_process(["simulate", config, "-o", tmp_path / "out"])
    assert_one_line_error(run, "steps x 4 vehicles need about")
    assert files_under(tmp_path) == {Path("config.toml")}
