"""``platoonlab launch`` as a user runs it: SIGTERM stops it cleanly; bad input is one line."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from platoonlab.io import bags

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def _launch(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "platoonlab", "launch", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("signals", [1, 3], ids=["once", "three-times"])
def test_sigterm_stops_the_launch_and_every_vehicle_cleanly(tmp_path: Path, signals: int) -> None:
    # Three signals in a row (an impatient user, a supervisor's retry) must not deadlock
    # the launcher's signal handling or its wait.
    cfg = tmp_path / "p.toml"
    cfg.write_text(PAPER.read_text() + "\n[runtime]\ntime_scale = 2.0\n")
    bag = tmp_path / "bag"
    proc = _launch(str(cfg), "--duration", "600", "--bag", str(bag))
    deadline = time.monotonic() + 60
    while not bags.segments(bag / "vehicle3") and time.monotonic() < deadline:
        time.sleep(0.2)
    for _ in range(signals):
        proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert "vehicle exit status 0: 0, 1: 0, 2: 0, 3: 0" in out
    for i in range(4):
        assert (bag / f"vehicle{i}" / "summary.json").is_file()
        assert not (bag / f"vehicle{i}" / bags.OPEN_DIR).exists()  # closed, not killed


def test_bad_config_is_one_line_and_status_2(tmp_path: Path) -> None:
    cfg = tmp_path / "p.toml"
    cfg.write_text(PAPER.read_text() + "\n[runtime]\ntime_scale = -1.0\n")
    proc = _launch(str(cfg), "--duration", "1")
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert err.strip().splitlines() == ["platoonlab: runtime.time_scale: must be > 0, got -1.0"]


def test_non_empty_bag_folder_is_refused(tmp_path: Path) -> None:
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "x").write_text("")
    proc = _launch(str(PAPER), "--duration", "1", "--bag", str(tmp_path / "bag"))
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 2
    assert "--bag" in err
    assert "not empty" in err
