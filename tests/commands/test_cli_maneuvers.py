"""``simulate`` and ``analyze`` of a config with ``[[maneuvers]]``: the maneuver's lines,
files and figure, the piecewise ``maneuvers`` block; a bad maneuver is one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_contract import EXAMPLES, assert_one_line_error, run_in_process


@pytest.mark.slow
def test_simulate_a_tail_join_reports_it_and_draws_its_figure(tmp_path: Path) -> None:
    out = tmp_path / "out"
    run = run_in_process(["simulate", EXAMPLES / "join_tail.toml", "-o", out])
    assert run.code == 0, run.describe()
    assert "MANEUVER 0: join of slot 3 from 5 s, DONE at" in run.stdout
    assert "join_request, " in run.stdout
    assert "phase initial: slots [0, 1, 2]: internally stable" in run.stdout
    assert "phase after maneuvers[0] (join 3): slots [0, 1, 2, 3]" in run.stdout
    assert (out / "maneuvers.png").stat().st_size > 10_000
    summary = json.loads((out / "summary.json").read_text())
    codes = [ev["code"] for ev in summary["maneuver_events"]]
    assert codes == ["join_request", "join_accept", "in_position", "merge", "merged", "done"]
    assert summary["maneuvers"][0]["done"] is True


def test_analyze_reports_every_phase_piecewise() -> None:
    run = run_in_process(["analyze", EXAMPLES / "leave_middle.toml", "--json"])
    assert run.code == 0, run.describe()
    doc = json.loads(run.stdout)
    phases = doc["maneuvers"]
    assert [ph["present"] for ph in phases] == [[0, 1, 2, 3, 4], [0, 1, 3, 4]]
    assert phases[1]["neighbors"] == {"1": [0], "3": [1, 0], "4": [3, 1]}
    for ph in phases:
        assert ph["internally_stable"] is True
        assert ph["h_min"] == pytest.approx(0.72, abs=0.01)  # the paper's 0.719 for r = 2
    text = run_in_process(["analyze", EXAMPLES / "leave_middle.toml"]).stdout
    assert "maneuver phases" in text
    assert "after maneuvers[0] (leave 2): slots [0, 1, 3, 4]: internally stable" in text


def test_a_bad_maneuver_is_one_line(tmp_path: Path) -> None:
    text = (EXAMPLES / "join_tail.toml").read_text().replace("vehicle = 3 ", "vehicle = 7 ")
    bad = tmp_path / "bad.toml"
    bad.write_text(text)
    run = run_in_process(["simulate", bad, "-o", tmp_path / "out"])
    assert_one_line_error(run, "maneuvers[0].vehicle: must be a follower slot (1..3), got 7")
    assert not (tmp_path / "out").exists()
