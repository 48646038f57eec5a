"""``platoonlab identify`` and ``compare``: outputs checked before reading the recording.

Seen on main before: ``identify -o`` into an unwritable place failed only after 45 s of
work. The recording given here is not even valid: an error about the output proves the
output was checked first.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_contract import assert_one_line_error, files_under, run_in_process, run_process

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


@pytest.fixture
def recording(tmp_path: Path) -> Path:
    path = tmp_path / "run.csv"
    path.write_text("this is no recording\n")
    return path


@pytest.fixture
def blocker(tmp_path: Path) -> Path:
    path = tmp_path / "file"
    path.write_text("")
    return path


@pytest.mark.timeout(120)
def test_identify_output_under_a_file(recording: Path, blocker: Path) -> None:
    run = run_in_process(["identify", recording, "-o", blocker / "identified.toml"])
    assert_one_line_error(run, "-o: cannot write", "is not a folder")


@pytest.mark.timeout(120)
def test_identify_output_is_a_folder(recording: Path, tmp_path: Path) -> None:
    run = run_in_process(["identify", recording, "-o", tmp_path])
    assert_one_line_error(run, "-o:", "is a folder, not a file")


@pytest.mark.timeout(120)
def test_identify_json_under_a_file(recording: Path, blocker: Path) -> None:
    run = run_in_process(["identify", recording, "--json", blocker / "ident.json"])
    assert_one_line_error(run, "--json: cannot write")


@pytest.mark.timeout(120)
def test_identify_bad_base_config(recording: Path, tmp_path: Path) -> None:
    run = run_in_process(["identify", recording, "-c", tmp_path, "-o", tmp_path / "i.toml"])
    assert_one_line_error(run, "is a directory")


@pytest.mark.timeout(120)
def test_valid_outputs_get_to_the_recording(recording: Path, tmp_path: Path) -> None:
    """With writable outputs the recording is read; its error leaves no file behind."""
    before = files_under(tmp_path)
    run = run_in_process(["identify", recording, "-o", tmp_path / "new" / "i.toml"])
    message = assert_one_line_error(run)
    assert "missing column" in message
    assert files_under(tmp_path) == before


@pytest.mark.timeout(120)
def test_compare_output_onto_a_file(recording: Path, blocker: Path) -> None:
    run = run_in_process(["compare", PAPER, recording, "-o", blocker])
    assert_one_line_error(run, "-o:", "exists and is not a folder")
    run = run_in_process(["compare", PAPER, recording, "-o", blocker / "sub"])
    assert_one_line_error(run, "-o: cannot write")


@pytest.mark.timeout(300)
def test_as_a_process(recording: Path, blocker: Path) -> None:
    run = run_process(["identify", recording, "-o", blocker / "identified.toml"])
    assert_one_line_error(run, "-o: cannot write")
