"""The commands' one progress bar: nothing off a terminal or when disabled, nothing for work
done before the delay, and the bar (erased afterwards) on a terminal once the delay passed."""

from __future__ import annotations

import io
import time

import pytest
from rich.console import Console

from platoonlab.commands import progress as progress_mod
from platoonlab.commands.progress import DelayedProgress

DEADLINE = 30.0  # [s] generous: the machine may be loaded


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.fixture
def terminal(monkeypatch: pytest.MonkeyPatch) -> _Terminal:
    """stderr as a terminal that records what the bar draws."""
    screen = _Terminal()
    real = Console

    def console(**kwargs: object) -> Console:
        assert kwargs == {"stderr": True}
        return real(file=screen, force_terminal=True, width=80)

    monkeypatch.setattr("rich.console.Console", console)
    return screen


def _wait_started(bar: DelayedProgress) -> None:
    deadline = time.monotonic() + DEADLINE
    while not bar._started:  # the timer thread starts the bar
        assert time.monotonic() < deadline, "the bar never appeared"
        time.sleep(0.01)


@pytest.mark.parametrize("total", [3, None])
def test_shown_after_the_delay_on_a_terminal(terminal: _Terminal, total: int | None) -> None:
    bar = DelayedProgress(total, "simulating", after=0.0, eta=True)
    with bar.shown():
        _wait_started(bar)
        bar.step("writing")
        bar.say("drawing")
        bar.count(2, 3)
    assert "drawing" in terminal.getvalue()
    assert not bar._started


def test_work_done_before_the_delay_prints_nothing(terminal: _Terminal) -> None:
    bar = DelayedProgress(3, "simulating", after=3600.0)
    with bar.shown():
        bar.step("writing")
    assert terminal.getvalue() == ""


def test_disabled_prints_nothing(terminal: _Terminal) -> None:
    bar = DelayedProgress(None, "design: searching", after=0.0, enabled=False)
    assert bar._bar is None  # no rich bar and no timer thread at all
    with bar.shown():
        bar.say("design: mapping")
        bar.step("design: done")
    assert not bar._started
    assert terminal.getvalue() == ""


def test_off_a_terminal_prints_nothing(capsys: pytest.CaptureFixture[str]) -> None:
    bar = DelayedProgress(5, "sweep", after=0.0, eta=True)
    assert bar._bar is None
    with bar.shown():
        bar.count(5, 5)
    assert capsys.readouterr().err == ""


def test_columns_spinner_for_unknown_work_and_eta_on_request() -> None:
    from rich.progress import SpinnerColumn, TimeRemainingColumn

    spinner = progress_mod._columns(None, eta=False)
    assert isinstance(spinner[0], SpinnerColumn)
    assert any(isinstance(c, TimeRemainingColumn) for c in progress_mod._columns(4, eta=True))
    assert not any(isinstance(c, TimeRemainingColumn) for c in progress_mod._columns(4, False))
