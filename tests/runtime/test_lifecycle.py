"""Vehicles do not outlive their launcher; a recorder that fails ends the launch non-zero.

Both drive ``platoonlab launch`` as a user does (a subprocess) and poll for the state they
wait for (psutil for the vehicle processes), with generous deadlines.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import psutil
import pytest

from platoonlab.runtime.lifeline import EXIT_MARGIN, SAFE_STOP_LIMIT

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
ROOT = Path(__file__).resolve().parents[2]

pytestmark = [pytest.mark.slow]


def config(tmp: Path) -> Path:
    text = PAPER.read_text(encoding="utf-8")
    text += "\n[runtime]\ntime_scale = 3.0\nbag_segment = 0.5\n"
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    return path


def launch(tmp: Path, *args: str) -> subprocess.Popen[str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    return subprocess.Popen(
        [sys.executable, "-m", "platoonlab", "launch", str(config(tmp)), *args],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def vehicles_of(proc: subprocess.Popen[str]) -> list[psutil.Process]:
    try:
        kids = psutil.Process(proc.pid).children()
    except psutil.NoSuchProcess:
        return []
    return [p for p in kids if "platoonlab.runtime.vehicle" in " ".join(p.cmdline())]


def poll(what: Callable[[], bool], timeout: float) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if what():
            return True
        time.sleep(0.1)
    return False


def test_vehicles_stop_and_exit_when_launch_is_sigkilled(tmp_path: Path) -> None:
    proc = launch(tmp_path, "--duration", "600")
    try:
        assert poll(lambda: len(vehicles_of(proc)) == 4, 120)
        kids = vehicles_of(proc)
        assert len(kids) == 4
        # Let the scenario run, so that the vehicles move when the launcher dies.
        time.sleep(5.0)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        bound = SAFE_STOP_LIMIT + EXIT_MARGIN  # the stated bound, lifeline docstring
        _, alive = psutil.wait_procs(kids, timeout=bound + 30.0)
        assert alive == [], [p.pid for p in alive]
    finally:
        for p in vehicles_of(proc):
            p.kill()
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_recorder_that_fails_during_the_run_stops_the_launch_non_zero(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    proc = launch(tmp_path, "--duration", "600", "--bag", str(bag))
    try:
        # Wait for closed segments, then take the folder away and put a file in its place.
        assert poll(lambda: any(bag.glob("*/seg_00001")), 120)
        bag.rename(tmp_path / "moved")
        bag.write_text("not a folder")
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode not in (0, None)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err
    assert len(lines) == 1, err
    assert lines[0].startswith("platoonlab:")
    assert "bag" in lines[0]


def test_gcs_silence_stops_a_vehicle_only_after_gcs_timeout() -> None:
    # A late GCS heartbeat (a loaded GCS host) must not stop the platoon; a silent GCS must.
    from platoonlab.runtime.lifeline import Lifeline

    line = Lifeline(parent=None, timeout=10.0)
    assert line.gone(50_000_000_000) is None  # no GCS heard yet: nothing to miss
    line.gcs_alive(0)
    assert line.gone(9_000_000_000) is None  # 9 s of silence < 10 s
    assert line.gone(10_500_000_000) == "no GCS heartbeat for 10 s"
    assert line.gone(10_600_000_000) == "no GCS heartbeat for 10 s"  # kept, not re-armed
