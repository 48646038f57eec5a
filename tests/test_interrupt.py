"""``sigint_deferred``: a Ctrl-C during a step that must happen whole acts after it."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from platoonlab.interrupt import sigint_deferred
from platoonlab.io.results import atomic_dir


@pytest.fixture
def raising_handler() -> Iterator[list[float]]:
    """SIGINT raises KeyboardInterrupt, as the CLI's guard does; the times it ran."""
    ran: list[float] = []

    def handle(_sig: int, _frame: object) -> None:
        ran.append(time.monotonic())
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGINT, handle)
    try:
        yield ran
    finally:
        signal.signal(signal.SIGINT, old)


def _sigint() -> None:
    os.kill(os.getpid(), signal.SIGINT)
    # The C handler only trips a flag; give the interpreter bytecodes to act on it.
    for _ in range(1000):
        pass


def test_the_handler_runs_after_the_block(raising_handler: list[float]) -> None:
    done: list[int] = []

    def step() -> None:
        with sigint_deferred():
            _sigint()
            done.append(len(raising_handler))  # not cut off by the signal, handler not run

    with pytest.raises(KeyboardInterrupt):
        step()
    assert done == [0]
    assert len(raising_handler) == 1
    assert signal.getsignal(signal.SIGINT) is not signal.default_int_handler


def test_no_signal_no_call(raising_handler: list[float]) -> None:
    with sigint_deferred():
        pass
    assert raising_handler == []


def test_an_interrupted_commit_renames_every_file(
    raising_handler: list[float], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out_dir = tmp_path / "out"
    real_replace = Path.replace
    renamed: list[str] = []

    def replace(self: Path, target: Path) -> Path:  # Ctrl-C after the first rename
        result = real_replace(self, target)
        renamed.append(Path(target).name)
        if len(renamed) == 1:
            _sigint()
        return result

    monkeypatch.setattr(Path, "replace", replace)

    def write() -> None:
        with atomic_dir(out_dir) as out:
            for name in ("a.csv", "b.json", "c.png"):
                out.path(name).write_text(name, encoding="utf-8")

    with pytest.raises(KeyboardInterrupt):
        write()
    assert sorted(p.name for p in out_dir.iterdir()) == ["a.csv", "b.json", "c.png"]
    assert len(raising_handler) == 1


def test_the_default_action_comes_after_the_block() -> None:
    code = (
        "import os, signal, sys\n"
        "from platoonlab.interrupt import sigint_deferred\n"
        "signal.signal(signal.SIGINT, signal.SIG_DFL)\n"
        "with sigint_deferred():\n"
        "    os.kill(os.getpid(), signal.SIGINT)\n"
        "    print('whole', flush=True)\n"
        "print('not reached', flush=True)\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == -signal.SIGINT
    assert proc.stdout.split() == ["whole"]
