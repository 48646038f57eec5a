"""Usage errors (a missing argument, an unknown option or command) keep the one-line
contract of issue 12: ``platoonlab: ...`` on one line, exit 2, instead of argparse's usage
block."""

from __future__ import annotations

import pytest
from cli_contract import assert_one_line_error, run_in_process, run_process


@pytest.mark.parametrize(
    ("args", "says"),
    [
        ((), "required"),
        (("nosuch",), "invalid choice"),
        (("analyze",), "analyze: the following arguments are required"),
        (("analyze", "examples/paper_tpf.toml", "--frobnicate"), "unrecognized arguments"),
        (("launch", "examples/paper_tpf_platform.toml", "--duration", "-inf"), "--duration"),
        (("map", "examples/paper_tpf.toml", "--x"), "--x"),
    ],
)
def test_usage_errors_are_one_line(args: tuple[str, ...], says: str) -> None:
    message = assert_one_line_error(run_in_process(args), says)
    assert "--help" in message


def test_usage_error_as_a_process() -> None:
    assert_one_line_error(run_process(["analyze"]), "required")
