"""``platoonlab check``: every example validates; a broken config is one line, exit 2."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_contract import (
    EXAMPLES,
    assert_one_line_error,
    example,
    run_in_process,
    run_process,
    with_value,
    write_config,
)

from platoonlab.config import load_config

ALL_EXAMPLES = sorted(EXAMPLES.glob("*.toml"))
PAPER = "paper_tpf.toml"


def test_examples_are_all_there() -> None:
    names = {p.name for p in ALL_EXAMPLES}
    assert {"paper_tpf.toml", "custom_controller.toml", "sweep_loss.toml"} <= names


@pytest.mark.timeout(300)
@pytest.mark.parametrize("path", ALL_EXAMPLES, ids=lambda p: p.name)
def test_every_example_passes(path: Path) -> None:
    run = run_in_process(["check", path])
    assert run.code == 0, run.describe()
    assert run.stderr == "", run.describe()
    lines = run.stdout.splitlines()
    assert len(lines) == 1, run.describe()  # one paragraph
    assert f"{path}: valid" in lines[0], run.describe()

    doc = json.loads(run_in_process(["check", path, "--json"]).stdout)
    assert doc["valid"] is True
    base = path if doc["kind"] == "config" else EXAMPLES / doc["config"]["source"]
    config = load_config(base)
    assert doc["config"]["vehicles"] == config.n
    assert doc["config"]["delay"] == config.delay
    assert doc["config"]["controller"] == config.controller.kind


@pytest.mark.timeout(120)
def test_the_summary_says_what_the_config_describes() -> None:
    text = run_in_process(["check", EXAMPLES / PAPER]).stdout
    for part in (
        "4 vehicles (the leader and 3 followers)",
        "topology mpf with r = 2 (5 links)",
        "controller linear (kp 0.1, kv 0.61, ka 0.41)",
        "fallback acc",
        "delay 0.05 s, no jitter, no loss",
        "leader: 3 segments (step, half-sine, brake-to-stop)",
        "simulation of 60 s at dt 0.01 s on the native engine",
        "Optional tables set: comms, leader.",
    ):
        assert part in text, text


@pytest.mark.timeout(120)
def test_a_custom_controller_is_checked() -> None:
    path = EXAMPLES / "custom_controller.toml"
    run = run_in_process(["check", path])
    assert run.code == 0, run.describe()
    assert "controller my_controller.py:MyController (kp 0.2, kd 0.7, kff 0.5)" in run.stdout


@pytest.mark.timeout(120)
def test_a_sweep_file_is_planned_with_its_base() -> None:
    run = run_in_process(["check", EXAMPLES / "sweep_loss.toml"])
    assert "valid sweep of 600 runs over comms.loss (6 values), comms.delay (4 values)" in (
        run.stdout
    ), run.describe()


@pytest.mark.timeout(120)
def test_subsystem_tables_are_validated_and_listed(tmp_path: Path) -> None:
    doc = example(PAPER)
    doc["runtime"] = {"platoon_id": "lab", "time_scale": 2.0}
    doc["ros1"] = {"namespace": "/magni{k}", "robots": [{"index": 2, "scan_center": 3.14}]}
    doc["sumo"] = {"step_method": "euler", "cut_in": {"at": 20.0, "ahead_of": 2}}
    doc["vehicles"] = [{"index": 2, "kp": 0.12}]
    run = run_in_process(["check", write_config(tmp_path, doc)])
    assert run.code == 0, run.describe()
    assert "with per-vehicle gains" in run.stdout
    assert "Optional tables set: comms, leader, runtime, ros1, sumo, vehicles." in run.stdout


BROKEN = {
    "nan gain": ("controller.kp", float("nan"), "controller.kp: must be finite, got nan"),
    "inf delay": ("comms.delay", float("inf"), "comms.delay: must be finite, got inf"),
    "unknown key": ("sim.durration", 60.0, "sim.durration: unknown key"),
    "wrong type": ("platoon.vehicles", "4", "platoon.vehicles: must be an integer, got '4'"),
    "bad ros1": ("ros1.scan_width", 0.0, "ros1.scan_width: must be > 0, got 0.0"),
    "ros1 robot beyond the platoon": (
        "ros1.robots",
        [{"index": 7}],
        "ros1.robots[0].index: must be < platoon.vehicles (4), got 7",
    ),
    "ros1 namespace": (
        "ros1.namespace",
        "/r{n}",
        "ros1.namespace: only {i} and {k} may be substituted",
    ),
    "bad sumo": ("sumo.cut_in", {"at": 1.0, "ahead_of": 0}, "sumo.cut_in.ahead_of: must be >= 1"),
    "missing sumo net": ("sumo.net", "nowhere.net.xml", "sumo.net: no such network file"),
    "bad runtime": ("runtime.gcs_port", 70000, "runtime.gcs_port: must be <= 65535"),
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", sorted(BROKEN))
def test_a_broken_config_is_one_line(tmp_path: Path, case: str) -> None:
    path, value, message = BROKEN[case]
    config = write_config(tmp_path, with_value(example(PAPER), path, value))
    assert_one_line_error(run_in_process(["check", config]), message)
    run = run_in_process(["check", config, "--json"])
    assert_one_line_error(run, message)
    assert run.stdout == ""


@pytest.mark.timeout(120)
def test_files_that_are_no_config_are_one_line(tmp_path: Path) -> None:
    missing = tmp_path / "missing.toml"
    assert_one_line_error(run_in_process(["check", missing]), "no such config file")
    assert_one_line_error(run_in_process(["check", tmp_path]), "is a directory")
    empty = tmp_path / "empty.toml"
    empty.write_text("\n", encoding="utf-8")
    assert_one_line_error(run_in_process(["check", empty]), "the config is empty")
    bad = tmp_path / "bad.toml"
    bad.write_text("[platoon\n", encoding="utf-8")
    assert_one_line_error(run_in_process(["check", bad]), "not valid TOML")


@pytest.mark.timeout(120)
def test_a_sweep_with_a_broken_base_is_one_line(tmp_path: Path) -> None:
    write_config(tmp_path, with_value(example(PAPER), "vehicle.tau", -1.0), "base.toml")
    sweep = tmp_path / "sweep.toml"
    sweep.write_text('base = "base.toml"\n[axes]\n"comms.loss" = [0.0, 0.1]\n', encoding="utf-8")
    assert_one_line_error(run_in_process(["check", sweep]), "base: vehicle.tau: must be >=")


@pytest.mark.process
@pytest.mark.timeout(300)
def test_as_a_process(tmp_path: Path) -> None:
    good = run_process(["check", EXAMPLES / PAPER], timeout=240)
    assert good.code == 0, good.describe()
    assert "valid" in good.stdout
    bad = write_config(tmp_path, with_value(example(PAPER), "controller.kp", float("nan")))
    assert_one_line_error(run_process(["check", bad], timeout=240), "controller.kp: must be finite")
