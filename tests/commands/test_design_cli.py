"""``platoonlab design``: written config round-trips through ``analyze --strict``; errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from platoonlab import cli

PAPER = Path(__file__).parents[2] / "examples" / "paper_tpf.toml"
FAST = [
    "--gains",
    "shared",
    "--criterion",
    "paper",
    "--bound",
    "h=0.3:0.45",
    "--resolution",
    "6",
    "--no-progress",
]


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_design_round_trips_through_analyze_strict(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_file = tmp_path / "sub" / "designed.toml"
    fig = tmp_path / "region.png"
    code, out, err = run(
        ["design", str(PAPER), "-o", str(out_file), "--plot", str(fig), "--json", *FAST], capsys
    )
    assert code == 0, err
    doc = json.loads(out)
    assert doc["feasible"] is True
    assert doc["written"] == str(out_file)
    h = doc["design"]["h"]
    assert 0.3 <= h < 0.78  # shorter than the paper's h, vehicle 1 included
    assert doc["original"]["kv"] == 0.61
    assert fig.read_bytes()[:4] == b"\x89PNG"
    text = out_file.read_text(encoding="utf-8")
    assert text.startswith("# Designed by `platoonlab design`")
    assert "string stable under" in text
    assert sorted(p.name for p in out_file.parent.iterdir()) == ["designed.toml"]
    code, out, _ = run(["analyze", str(out_file), "--strict", "--criterion", "paper"], capsys)
    assert code == 0
    assert "chosen: paper" in out


def test_infeasible_request_exits_1_and_writes_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_file = tmp_path / "designed.toml"
    argv = ["design", str(PAPER), "-o", str(out_file), "--criterion", "paper", "--gains", "shared"]
    code, out, _ = run([*argv, "--bound", "h=0.05:0.1", "--resolution", "5"], capsys)
    assert code == 1
    assert "INFEASIBLE" in out
    assert "closest point" in out
    assert not out_file.exists()


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--bound", "zz=1:2"], "--bound: cannot bound 'zz'"),
        (["--bound", "kp=2:1"], "--bound: need finite LO <= HI"),
        (["--robust", "vehicle.length=1:2"], "--robust: cannot vary 'vehicle.length'"),
        (["--criterion", "bogus"], "--criterion: unknown criterion 'bogus'"),
        (["--weights", "speed=2"], "--weights: expected"),
        (["--gains", "per-vehicle", "--objective", "margin"], "--gains per-vehicle: only with"),
    ],
)
def test_bad_input_is_one_line_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    code, out, err = run(["design", str(PAPER), "-o", str(tmp_path / "x.toml"), *extra], capsys)
    assert code == 2
    assert err.startswith("platoonlab: ")
    assert message in err
    assert err.count("\n") == 1
    assert out == ""


def test_unwritable_output_fails_before_the_search(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x", encoding="utf-8")
    code, _, err = run(["design", str(PAPER), "-o", str(blocker / "d.toml")], capsys)
    assert code == 2
    assert "not a writable directory" in err


def test_analyze_names_every_criterion_on_the_paper(capsys: pytest.CaptureFixture[str]) -> None:
    # The criteria disagree on the paper's platoon: ||E_2/E_1||∞ = 0.9077 holds, vehicle 1's
    # ||P_1/P_0||∞ = ||H_1||∞ = 1.0796 (r_1 = 1) does not.
    code, out, _ = run(["analyze", str(PAPER), "--json"], capsys)
    assert code == 0
    doc = json.loads(out)
    crit = doc["string_criteria"]
    assert doc["string_criterion"] == "error"
    assert crit["error"]["holds"] is True
    assert crit["position"]["holds"] is False
    assert crit["paper"]["holds"] is False
    assert crit["all"]["holds"] is False
    assert crit["position"]["margin"] == pytest.approx(1 - 1.0796, abs=1e-4)
    assert doc["string_stable"] is True  # the old key keeps its meaning
    assert run(["analyze", str(PAPER), "--strict"], capsys)[0] == 0
    assert run(["analyze", str(PAPER), "--strict", "--criterion", "position"], capsys)[0] == 1
    assert run(["analyze", str(PAPER), "--strict", "--criterion", "all"], capsys)[0] == 1


def test_the_design_is_simulated_and_a_spacing_error_limit_binds(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Issue 17: every design is also simulated with the config's leader profile (here the
    # example's -0.2 m/s^2 brake-to-stop); a limit on the spacing error it reaches is a
    # constraint of the search. 1 mm is far below what any loop reaches under that brake:
    # no candidate meets it, and the report names the simulated limit as what binds.
    out_file = tmp_path / "designed.toml"
    argv = ["design", str(PAPER), "-o", str(out_file), "--json", *FAST]
    code, out, err = run([*argv, "--max-spacing-error", "0.001"], capsys)
    assert code == 1, err
    doc = json.loads(out)
    assert doc["feasible"] is False
    assert "--max-spacing-error 0.001 m" in doc["reason"]
    assert doc["closest"]["max_spacing_error"] > 0.001
    assert doc["max_spacing_error"] == 0.001
    assert doc["simulated_candidates"] > 0
    assert doc["written"] is None
    assert not out_file.exists()
    code, out, err = run([*argv, "--max-spacing-error", "50"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["simulation"]["holds"] is True
    assert doc["design"]["max_spacing_error"] == pytest.approx(
        doc["simulation"]["max_spacing_error"]
    )  # the search's simulation is the final check's
    assert out_file.exists()
