"""``platoonlab gcs`` on bad input: one line on stderr, exit status 2, nothing started."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.cli import main

from .conftest import SyntheticRun

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["gcs"], "platoonlab: gcs: give a CONFIG (live platoon) or --replay BAG\n"),
        (["gcs", "--replay", "no/such/bag"], "platoonlab: no/such/bag: no such bag folder\n"),
        ([str(PAPER), "--duration", "0"], "platoonlab: --duration: must be > 0 s, got 0.0\n"),
        ([str(PAPER), "--port", "70000"], "platoonlab: --port: must be in 0..65535, got 70000\n"),
        (
            [str(PAPER), "--attach"],
            "platoonlab: runtime.vehicle_listen: --attach needs the vehicles' endpoints"
            " (or run `platoonlab gcs CONFIG` to launch the platoon with the page)\n",
        ),
    ],
)
def test_bad_input_is_one_line_and_exit_2(
    argv: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    if argv[0] != "gcs":
        argv = ["gcs", *argv]
    assert main(argv) == 2
    out = capsys.readouterr()
    assert out.err == message
    assert out.out == ""


def test_a_replay_speed_out_of_range_is_refused(
    synthetic_run: SyntheticRun, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["gcs", "--replay", str(synthetic_run.path), "--speed", "1000", "--port", "0"]
    assert main(argv) == 2
    assert capsys.readouterr().err == (
        "platoonlab: speed: replay speed must be in [0.05, 50.0], got 1000.0\n"
    )
