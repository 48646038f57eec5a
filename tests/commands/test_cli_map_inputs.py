"""``platoonlab map`` on bad input: the grid and the output are checked first (issue 12).

Seen on main before: a 2000 x 2000 grid hung silently before any progress.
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
    write_config,
)

from platoonlab import bounds

PAPER = "paper_tpf.toml"
X = "--x=controller.kp=0.01:0.5:{n}"
Y = "--y=controller.kv=0:2:{n}"


def _map(tmp_path: Path, *args: str, out: Path | None = None) -> tuple:
    config = write_config(tmp_path, example(PAPER))
    target = out if out is not None else tmp_path / "maps" / "map.png"
    return run_in_process(["map", config, *args, "-o", target]), target


@pytest.mark.timeout(120)
def test_a_huge_grid_is_refused_with_the_limit(tmp_path: Path) -> None:
    run, out = _map(tmp_path, X.format(n=2000), Y.format(n=2000))
    assert_one_line_error(run, f"at most {bounds.MAP_POINTS_MAX} grid points", "2000 x 2000")
    assert not out.parent.exists()
    run, _ = _map(tmp_path, X.format(n=10**12), Y.format(n=3))
    assert_one_line_error(run, "--x: NUM must be <=")


@pytest.mark.timeout(120)
def test_axis_ends_obey_the_config_bounds(tmp_path: Path) -> None:
    run, _ = _map(tmp_path, "--x=controller.kp=0.01:inf:5", Y.format(n=5))
    assert_one_line_error(run, "--x: START and STOP must be finite")
    run, _ = _map(tmp_path, X.format(n=5), "--y=comms.delay=0:1e9:5")
    assert_one_line_error(run, "--y: comms.delay: must be <= 60")
    run, _ = _map(tmp_path, "--x=controller.kp=0.01:1e19:5", Y.format(n=5))
    assert_one_line_error(run, "--x: controller.kp: must be within")


@pytest.mark.timeout(120)
def test_the_general_analysis_takes_fewer_points(tmp_path: Path) -> None:
    doc = example(PAPER)
    doc["vehicles"] = [{"index": 2, "tau": 0.5}]  # heterogeneous: no closed form
    config = write_config(tmp_path, doc)
    run = run_in_process(
        ["map", config, X.format(n=200), Y.format(n=200), "-o", tmp_path / "m.png"]
    )
    assert_one_line_error(run, "not homogeneous MPF", "at most 2500 points for 4 vehicles")


@pytest.mark.timeout(120)
def test_unwritable_output_is_refused_first(tmp_path: Path) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("")
    run, _ = _map(tmp_path, X.format(n=2000), Y.format(n=2000), out=blocker / "map.png")
    assert_one_line_error(run, "-o: cannot write", "is not a folder")
    run, _ = _map(tmp_path, X.format(n=5), Y.format(n=5), out=tmp_path)
    assert_one_line_error(run, "-o:", "is a folder, not a file")
    assert files_under(tmp_path) == {Path("config.toml"), Path("file")}


@pytest.mark.timeout(300)
def test_a_small_map_writes_both_files(tmp_path: Path) -> None:
    run, out = _map(tmp_path, X.format(n=6), Y.format(n=5))
    assert run.code == 0, run.describe()
    assert files_under(out.parent) == {Path("map.png"), Path("map.json")}


@pytest.mark.timeout(300)
def test_as_a_process(tmp_path: Path) -> None:
    config = write_config(tmp_path, example(PAPER))
    run = run_process(["map", config, X.format(n=2000), Y.format(n=2000), "-o", tmp_path / "m.png"])
    assert_one_line_error(run, "grid points")
    assert files_under(tmp_path) == {Path("config.toml")}
