"""``platoonlab analyze``: report, --json, --plot, --strict and one-line errors (exit 2)."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from platoonlab import cli

PAPER = Path(__file__).parents[2] / "examples" / "paper_tpf.toml"


def run(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = cli.main(["analyze", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def variant(tmp_path: Path, old: str, new: str, name: str = "variant.toml") -> Path:
    text = PAPER.read_text(encoding="utf-8")
    assert old in text
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


def test_prints_the_report_as_a_process() -> None:
    proc = subprocess.run(
        [sys.executable, "-m", "platoonlab.cli", "analyze", str(PAPER)],
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Verdicts (whole platoon)" in proc.stdout
    assert "EXACT" in proc.stdout
    assert "SUFFICIENT" in proc.stdout
    assert proc.stderr == ""


def test_json_only_on_stdout(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run([str(PAPER), "--json"], capsys)
    assert code == 0
    doc = json.loads(out)  # nothing but the document
    for key in (
        "h_min",
        "string_stable",
        "internally_stable",
        "sufficient_conditions_hold",
        "hinf",
        "delay_margin",
        "vehicles",
        "conditions",
    ):
        assert key in doc
    # Table two_pf_parameters: h_min = 0.719 (eq. hmin_criteria).
    assert doc["h_min"] == pytest.approx(0.7197, abs=5e-5)


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("tau = 0.9 ", "tau = 0.9 ", 0),  # the paper: exactly string and internally stable
        ("tau = 0.9 ", "tau = 0.2 ", 1),  # ||E_2/E_1||∞ = 4.05: spacing errors amplify
        ("delay = 0.05", "delay = 2.0", 1),  # beyond the exact delay margin 1.154 s
    ],
)
def test_strict_exit_codes(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, expected: int
) -> None:
    code, out, _ = run([str(variant(tmp_path, old, new)), "--strict", "--json"], capsys)
    assert code == expected
    doc = json.loads(out)
    assert (doc["string_stable"] and doc["internally_stable"]) == (expected == 0)
    # Without --strict the verdict never changes the exit status.
    assert run([str(variant(tmp_path, old, new)), "--json"], capsys)[0] == 0


def test_plot_writes_the_figure_atomically(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out_file = tmp_path / "a" / "b" / "fig.png"
    code, out, _ = run([str(PAPER), "--plot", str(out_file)], capsys)
    assert code == 0
    assert out_file.read_bytes()[:4] == b"\x89PNG"
    assert [p.name for p in out_file.parent.iterdir()] == ["fig.png"]
    assert str(out_file) in out


def test_plot_to_an_unknown_format_fails_cleanly(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = tmp_path / "fig.nosuchformat"
    code, _out, err = run([str(PAPER), "--plot", str(target)], capsys)
    assert code == 2
    assert err.startswith("platoonlab: ")
    assert err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []  # no half-written file


BAD = [
    ("tau = 0.9 ", "tau = -0.9 ", "vehicle.tau: must be >= 0.001"),
    ("predecessors = 2", "predecessors = 4", "platoon.predecessors: must be < platoon.vehicles"),
    ("kv = 0.61", "kv = 0.61\nkq = 1.0", "kq: unknown key"),
    ("kp = 0.1", 'kp = "fast"', "controller.kp: must be a number"),
]


@pytest.mark.parametrize(("old", "new", "message"), BAD)
def test_bad_config_gives_one_line_and_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], old: str, new: str, message: str
) -> None:
    code, out, err = run([str(variant(tmp_path, old, new))], capsys)
    assert code == 2
    assert out == ""
    assert err.startswith("platoonlab: ")
    assert err.count("\n") == 1
    assert message in err


@pytest.mark.parametrize(
    ("content", "message"),
    [("", "the config is empty"), ("this is not = = toml", "not valid TOML")],
)
def test_empty_or_non_toml_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], content: str, message: str
) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(content, encoding="utf-8")
    code, out, err = run([str(path)], capsys)
    assert code == 2
    assert out == ""
    assert err.startswith("platoonlab: ")
    assert err.count("\n") == 1
    assert message in err


# A user controller that offers no linearisation (no ``linearize``): simulated, not analysed.
OPAQUE = """
from typing import Any, ClassVar
import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict

class Gains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)
    kp: float = 0.2

@njit
def law(i, nbrs, p, v, a, u, known, gap, gap_rate, headway, standstill, length, params, mem, dt):
    return params[0] * (gap - headway[i] * v[i] - standstill[i])

class Opaque:
    kind: ClassVar[str] = "opaque"
    Params: ClassVar[type[Gains]] = Gains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = law

    @classmethod
    def pack(cls, gains: Any, vehicle: Any, config: Any) -> Any:
        return np.array([gains.kp])
"""


def test_missing_file_and_controller_without_linearisation(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code, _, err = run([str(tmp_path / "nope.toml")], capsys)
    assert code == 2
    assert "no such config file" in err
    (tmp_path / "opaque.py").write_text(OPAQUE, encoding="utf-8")
    old = 'kind = "linear"\nkp = 0.1\nkv = 0.61\nka = 0.41'
    opaque = variant(tmp_path, old, 'kind = "opaque.py:Opaque"')
    code, _, err = run([str(opaque)], capsys)
    assert code == 2
    assert err.startswith("platoonlab: controller.kind: controller 'opaque.py:Opaque' offers no")
    assert err.count("\n") == 1
    acc = variant(tmp_path, old, 'kind = "acc"', name="acc.toml")  # ACC offers its own
    assert run([str(acc)], capsys)[0] == 0
