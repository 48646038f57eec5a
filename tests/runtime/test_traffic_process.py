"""The traffic process on its own: it beats, and stops cleanly on Ctrl-C (SIGINT) and
SIGTERM; a wrong index is one line on stderr and exit 2."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from mruntime_cases import CUT_IN, JOIN_TAIL, write

from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.launch import free_port

pytestmark = [pytest.mark.process]

ROOT = Path(__file__).resolve().parents[2]
SECRET = "t" * 32
PID = "mplatoon"


def _env() -> dict[str, str]:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "PLATOONLAB_KEY": SECRET}
    env.pop("PLATOONLAB_KEYRING", None)
    return env


def _traffic(config: Path, k: int, listen: str) -> subprocess.Popen[str]:
    argv = [sys.executable, "-m", "platoonlab.runtime.traffic", str(config), str(k)]
    return subprocess.Popen(
        [*argv, "--listen", listen],
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["sigint", "sigterm"])
def test_the_traffic_process_beats_and_stops_cleanly(tmp_path: Path, sig: int) -> None:
    path = write(tmp_path, [CUT_IN])
    listen = f"tcp/127.0.0.1:{free_port()}"
    proc = _traffic(path, 0, listen)
    beats = threading.Event()

    def beat(rec: Received) -> None:
        if keys.traffic_index(rec.key) == 0:
            beats.set()

    try:
        with Bus([], [listen], SECRET.encode(), vehicles=4) as bus:
            bus.subscribe(keys.traffics(PID, "heartbeat"), beat)
            end = time.monotonic() + 120.0  # imports and Zenoh on a loaded machine
            while not beats.is_set() and proc.poll() is None and time.monotonic() < end:
                beats.wait(0.2)
        assert beats.is_set(), proc.stderr.read() if proc.stderr else ""
        proc.send_signal(sig)
        out, err = proc.communicate(timeout=60.0)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, err
    assert "traffic 0: 0 truth messages" in out  # never STARTed: nothing published
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("maneuvers", "k", "text"),
    [
        ([CUT_IN], 3, "traffic index: must be in 0..0, got 3"),
        ([JOIN_TAIL], 0, "traffic index: the config has no cut-in"),
    ],
)
def test_a_wrong_traffic_index_is_one_line(
    tmp_path: Path, maneuvers: list[dict[str, object]], k: int, text: str
) -> None:
    path = write(tmp_path, maneuvers)
    proc = _traffic(path, k, f"tcp/127.0.0.1:{free_port()}")
    out, err = proc.communicate(timeout=120.0)
    assert proc.returncode == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"platoonlab traffic {k}: {text}")
    assert not out
