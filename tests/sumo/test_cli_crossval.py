"""`platoonlab crossval CONFIG`: the agreement table, --json, and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import platoonlab.sumo  # noqa: F401 - collected only with the extra (see conftest)
from platoonlab.cli import main

CONFIG = """
[platoon]
vehicles = 3
topology = "pf"

[vehicle]
tau = 0.6
length = 4.0

[spacing]
headway = 1.0
standstill = 2.0

[controller]
kind = "ploeg"
kp = 0.25
kd = 0.6
delay_own_state = false

[comms]
delay = 0.1

[[leader.segments]]
kind = "step"
start = 1.0
end = 3.0
value = 1.0

[sim]
duration = 6.0
dt = 0.01
"""


def _write(tmp_path: Path, text: str = CONFIG) -> Path:
    path = tmp_path / "platoon.toml"
    path.write_text(text)
    return path


def test_table_and_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = _write(tmp_path)
    assert main(["crossval", str(path)]) == 0
    out = capsys.readouterr().out
    assert "ploeg: platoonlab law vs Plexe in SUMO CC: agree" in out
    assert "native engine vs SUMO co-simulation: agree" in out
    assert "spacing_error: max |diff|" in out
    assert main(["crossval", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["ok"] is True
    assert doc["law"]["max_diff"]["spacing_error"] <= doc["law"]["tolerance"]["spacing_error"]
    assert set(doc["plant"]["max_diff"]) == {"p", "v", "a", "u", "spacing_error"}


def test_config_plexe_cannot_run_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = _write(tmp_path, CONFIG.replace("delay = 0.1", "delay = 0.1\nloss = 0.2"))
    assert main(["crossval", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("platoonlab: comms.loss: Plexe's controllers get")
    assert err.count("\n") == 1
    # The plant comparison alone runs any config.
    assert main(["crossval", str(path), "--plant-only", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["law"] is None


def test_needs_config_or_random(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["crossval"]) == 2
    assert capsys.readouterr().err == "platoonlab: crossval: give either CONFIG or --random N\n"
    assert main(["crossval", "--random", "0"]) == 2
    assert "--random: must be >= 1, got 0" in capsys.readouterr().err


def test_random_scenarios_summary(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["crossval", "--random", "1", "--seed", "3", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["summary"]["scenarios"] == 1
    assert doc["runs"][0]["scenario"]["kind"] in ("ploeg", "acc")
    assert doc["summary"]["disagreements"] == 0, doc["runs"][0]
