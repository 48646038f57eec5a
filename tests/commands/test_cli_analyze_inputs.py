"""``platoonlab analyze`` on bad input: one line, exit 2, detected before the work (issue 12).

Each case was seen on main before: ``kp = inf`` raised a LinAlgError, a gain of 1.8e19 and
``comms.delay = 1e9`` hung, 300 vehicles ran for more than 300 s in silence.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from cli_contract import (
    assert_contract,
    assert_one_line_error,
    example,
    files_under,
    run_in_process,
    run_process,
    with_value,
    write_config,
)

from platoonlab import bounds

PAPER = "paper_tpf.toml"

BAD_VALUES = {
    "kp inf": ("controller.kp", float("inf"), "controller.kp: must be finite, got inf"),
    "kv -inf": ("controller.kv", float("-inf"), "controller.kv: must be finite, got -inf"),
    "ka nan": ("controller.ka", float("nan"), "controller.ka: must be finite, got nan"),
    "gain 1.8e19": ("controller.kp", 1.8e19, "controller.kp: must be within ±1e+06"),
    "tau inf": ("vehicle.tau", float("inf"), "vehicle.tau: must be finite, got inf"),
    "tau huge": ("vehicle.tau", 1e19, "vehicle.tau: must be <= 100"),
    "delay 1e9": ("comms.delay", 1e9, "comms.delay: must be <= 60"),
    "duration 2^63": ("sim.duration", 2**63 - 1, "sim.duration: must be <= 1e+07"),
    "duration inf": ("sim.duration", float("inf"), "sim.duration: must be finite, got inf"),
    "headway huge": ("spacing.headway", 1e12, "spacing.headway: must be <= 100"),
    "segment nan": (
        "leader.segments[0].value",
        float("nan"),
        "leader.segments[0].value: must be finite, got nan",
    ),
    "vehicles huge": ("platoon.vehicles", 2**62, "platoon.vehicles: must be <= 10000"),
}


@pytest.mark.timeout(120)
@pytest.mark.parametrize("case", sorted(BAD_VALUES))
def test_bad_value_is_one_line(tmp_path: Path, case: str) -> None:
    path, value, message = BAD_VALUES[case]
    config = write_config(tmp_path, with_value(example(PAPER), path, value))
    assert_one_line_error(run_in_process(["analyze", config]), message)


@pytest.mark.timeout(120)
def test_override_and_extra_gain_sections_are_checked(tmp_path: Path) -> None:
    doc = example(PAPER)
    doc["vehicles"] = [{"index": 2, "kp": float("inf")}]
    run = run_in_process(["analyze", write_config(tmp_path, doc)])
    assert_one_line_error(run, "vehicles[0].kp: must be finite, got inf")
    doc["vehicles"] = [{"index": 2, "ka": -1e300}]
    run = run_in_process(["analyze", write_config(tmp_path, doc)])
    assert_one_line_error(run, "vehicles[0].ka: must be >= 0")
    doc["vehicles"] = [{"index": 2, "tau": 1e19}]
    run = run_in_process(["analyze", write_config(tmp_path, doc)])
    assert_one_line_error(run, "vehicles[0].tau: must be <= 100")
    doc = example(PAPER)
    doc["fallback"] = {"kind": "acc", "kp": 1e19}
    run = run_in_process(["analyze", write_config(tmp_path, doc)])
    assert_one_line_error(run, "fallback.kp: must be within ±1e+06")


@pytest.mark.timeout(120)
def test_too_many_vehicles_is_refused_before_the_work(tmp_path: Path) -> None:
    doc = with_value(example(PAPER), "platoon.vehicles", 300)
    run = run_in_process(["analyze", write_config(tmp_path, doc)])
    message = assert_one_line_error(
        run, "platoon.vehicles", f"at most {bounds.ANALYZE_VEHICLES_MAX}"
    )
    assert "got 300" in message


@pytest.mark.timeout(300)
def test_extreme_but_valid_gains_finish(tmp_path: Path) -> None:
    """The largest gains with the quickest lag and the longest delay: crossings repeat every
    few ns, yet the report lists a bounded number of them and exits 0 or 1."""
    doc = example(PAPER)
    doc["controller"] = {
        "kind": "linear",
        "kp": bounds.GAIN_MAX,
        "kv": bounds.GAIN_MAX,
        "ka": bounds.GAIN_MAX,
    }
    doc = with_value(doc, "vehicle.tau", bounds.TAU_MIN)
    doc = with_value(doc, "comms.delay", bounds.DELAY_MAX)
    run = run_in_process(["analyze", write_config(tmp_path, doc), "--json"])
    assert_contract(run)
    assert run.code == 0, run.describe()


@pytest.mark.timeout(120)
def test_plot_that_cannot_be_written_is_refused_first(tmp_path: Path) -> None:
    config = write_config(tmp_path, with_value(example(PAPER), "platoon.vehicles", 300))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    # The output is checked before the size, so the message is about --plot.
    run = run_in_process(["analyze", config, "--plot", blocker / "fig.png"])
    assert_one_line_error(run, "--plot: cannot write", "is not a folder")
    run = run_in_process(["analyze", config, "--plot", tmp_path])
    assert_one_line_error(run, "--plot:", "is a folder")


@pytest.mark.timeout(120)
def test_config_that_is_not_a_file(tmp_path: Path) -> None:
    assert_one_line_error(run_in_process(["analyze", tmp_path]), "is a directory")
    assert_one_line_error(run_in_process(["analyze", tmp_path / "no.toml"]), "no such config")
    binary = tmp_path / "latin1.toml"
    binary.write_bytes(b"[platoon]\nname = '\xe9'\n")
    assert_one_line_error(run_in_process(["analyze", binary]), "not UTF-8")
    broken = tmp_path / "broken.toml"
    broken.write_text("[platoon\nvehicles = 4\n")
    assert_one_line_error(run_in_process(["analyze", broken]), "not valid TOML")
    assert files_under(tmp_path) == {Path("latin1.toml"), Path("broken.toml")}


@pytest.mark.timeout(600)
def test_as_processes(tmp_path: Path) -> None:
    """A handful through the real entry point (stderr, exit status, no warnings)."""
    inf = write_config(tmp_path, with_value(example(PAPER), "controller.kp", float("inf")))
    assert_one_line_error(run_process(["analyze", inf]), "controller.kp: must be finite")
    big = write_config(tmp_path, with_value(example(PAPER), "platoon.vehicles", 500), "n.toml")
    assert_one_line_error(run_process(["analyze", big]), "platoon.vehicles")
    assert_one_line_error(run_process(["analyze", tmp_path]), "is a directory")
