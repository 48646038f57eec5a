"""`platoonlab simulate --engine sumo`: the same outputs as the native engine, from the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pandas as pd

import platoonlab.sumo  # noqa: F401 - collected only with the extra (see conftest)

ROOT = Path(__file__).resolve().parents[2]


def _short(tmp_path: Path, extra: str = "") -> Path:
    text = (ROOT / "examples" / "paper_tpf.toml").read_text()
    text = text.replace("duration = 60.0", "duration = 12.0") + extra
    path = tmp_path / "short.toml"
    path.write_text(text)
    return path


def _simulate(config: Path, out: Path, *extra: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "platoonlab",
            "simulate",
            str(config),
            "-o",
            str(out),
            "--no-plots",
            *extra,
        ],
        capture_output=True,
        text=True,
        check=False,
    )


def test_sumo_engine_writes_what_the_native_one_writes(tmp_path: Path) -> None:
    config = _short(tmp_path)
    native, sumo = tmp_path / "native", tmp_path / "sumo"
    assert _simulate(config, native).returncode == 0
    proc = _simulate(config, sumo, "--engine", "sumo")
    assert proc.returncode == 0, proc.stderr
    a = pd.read_parquet(native / "trajectory.parquet")
    b = pd.read_parquet(sumo / "trajectory.parquet")
    assert list(a.columns) == list(b.columns)
    assert len(a) == len(b)
    # The co-simulation's plant is SUMO's (backward-Euler lag): agreement within the
    # tolerance derived in platoonlab.sumo.crossval (3 % of the peak + 1 mm) on the errors.
    ea, eb = a["spacing_error"].to_numpy(), b["spacing_error"].to_numpy()
    peak = max(abs(ea[~pd.isna(ea)]).max(), 1e-9)
    assert abs(ea - eb)[~pd.isna(ea)].max() <= 0.03 * peak + 1e-3
    assert json.loads((sumo / "summary.json").read_text())["collisions"] == []


def test_engine_from_the_config_and_a_bad_sumo_table(tmp_path: Path) -> None:
    config = _short(tmp_path, '\n[sumo]\ndriver = "nobody"\n')
    text = config.read_text().replace("dt = 0.01", 'dt = 0.01\nengine = "sumo"')
    config.write_text(text)
    proc = _simulate(config, tmp_path / "o")
    assert proc.returncode == 2
    assert proc.stderr.strip().startswith("platoonlab: sumo.driver: must be one of")
    assert not (tmp_path / "o").exists()
