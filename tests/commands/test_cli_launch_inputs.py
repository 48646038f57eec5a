"""``platoonlab launch`` as a user runs it (subprocess): a bad ``--duration`` or ``--bag`` is
one line on stderr and exit 2 before any vehicle process starts, and nothing is created."""

from __future__ import annotations

import os
import subprocess
import sys
import time
import uuid
from collections.abc import Sequence
from pathlib import Path

import psutil
import pytest

ROOT = Path(__file__).resolve().parents[2]
PLATFORM = ROOT / "examples" / "paper_tpf_platform.toml"
DEADLINE = 120.0  # [s] generous bound for a loaded machine


def tagged(tag: str) -> list[psutil.Process]:
    """Live processes whose environment carries ``tag`` (vehicles inherit the launcher's)."""
    found = []
    for p in psutil.process_iter():
        try:
            if p.environ().get("PLATOONLAB_TEST_TAG") == tag and (
                p.status() != psutil.STATUS_ZOMBIE
            ):
                found.append(p)
        except (psutil.NoSuchProcess, psutil.AccessDenied, psutil.ZombieProcess):
            continue
    return found


def launch(tmp_path: Path, options: Sequence[str]) -> str:
    """Run ``launch`` with ``options``; assert exit 2, one line, no vehicle ever started."""
    tag = uuid.uuid4().hex
    env = dict(os.environ, PLATOONLAB_TEST_TAG=tag, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen(
        [sys.executable, "-m", "platoonlab", "launch", str(PLATFORM), *options],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    vehicles_seen = False
    end = time.monotonic() + DEADLINE
    while proc.poll() is None and time.monotonic() < end:
        if any("platoonlab.runtime.vehicle" in " ".join(p.cmdline()) for p in tagged(tag)):
            vehicles_seen = True
        time.sleep(0.02)
    if proc.poll() is None:
        proc.kill()
    out, err = proc.communicate(timeout=DEADLINE)
    assert not vehicles_seen, "a vehicle process started"
    assert proc.returncode == 2, (out, err)
    assert not tagged(tag)
    assert "Traceback" not in err, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("platoonlab: "), err
    assert not (tmp_path / "bags").exists()
    return lines[0]


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf", "-inf", "1e400"])
def test_duration_must_be_finite_and_positive(tmp_path: Path, value: str) -> None:
    line = launch(tmp_path, [f"--duration={value}"])  # "=": argparse takes "-inf" for an option
    assert line.startswith("platoonlab: --duration: must be a finite number of seconds > 0")


def test_bag_onto_an_existing_file(tmp_path: Path) -> None:
    target = tmp_path / "run.mcap"
    target.write_text("not a bag", encoding="utf-8")
    assert "exists and is not a folder" in launch(tmp_path, ["--bag", str(target)])
    assert target.read_text(encoding="utf-8") == "not a bag"


def test_bag_into_a_folder_that_holds_files(tmp_path: Path) -> None:
    target = tmp_path / "results"
    target.mkdir()
    (target / "notes.txt").write_text("x", encoding="utf-8")
    assert "exists and is not empty" in launch(tmp_path, ["--bag", str(target)])
    assert [p.name for p in target.iterdir()] == ["notes.txt"]


def test_bag_under_a_file(tmp_path: Path) -> None:
    a_file = tmp_path / "a_file"
    a_file.write_text("x", encoding="utf-8")
    line = launch(tmp_path, ["--bag", str(a_file / "bag")])
    assert f"cannot create {a_file / 'bag'}: {a_file} is not a folder" in line


@pytest.mark.parametrize("place", ["/proc/platoonlab-bag", "/sys/platoonlab/bag"])
def test_bag_where_nothing_can_be_written(tmp_path: Path, place: str) -> None:
    # Even root cannot create files in /proc or /sys (permission bits would not show it).
    assert "--bag: cannot write to /" in launch(tmp_path, ["--bag", place])
    assert not Path(place).exists()
