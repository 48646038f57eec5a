"""The watchdog's state machine, driven with explicit times."""

from __future__ import annotations

import pytest

from platoonlab.ros1.watchdog import State, Watchdog


def test_states_and_speeds() -> None:
    w = Watchdog(timeout=0.15)
    assert w.output(0.0) == (0.0, State.WAITING)
    w.command(1.0, 0.4)
    assert w.output(1.1) == (0.4, State.ACTIVE)
    assert w.output(1.15) == (0.4, State.ACTIVE)  # exactly the timeout: still fresh
    assert w.output(1.16) == (0.0, State.SILENT)
    w.command(2.0, 0.3)  # the vehicle process is back
    assert w.output(2.01) == (0.3, State.ACTIVE)


def test_estop_is_latched_until_release() -> None:
    w = Watchdog(timeout=0.15)
    w.command(0.0, 0.5)
    w.estop()
    assert w.output(0.0) == (0.0, State.ESTOP)
    w.command(0.01, 0.5)  # the vehicle still commands: ignored
    assert w.output(0.02) == (0.0, State.ESTOP)
    w.release()
    assert w.output(0.03) == (0.0, State.WAITING)


def test_non_finite_command_is_a_stop() -> None:
    w = Watchdog(timeout=0.15)
    w.command(0.0, float("nan"))
    assert w.output(0.01) == (0.0, State.ACTIVE)


@pytest.mark.parametrize("last", [0.0, 0.0049, 0.013, 0.0199])
def test_zero_within_timeout_plus_one_period(last: float) -> None:
    # Checked every 1/rate = 20 ms: the first zero comes at most timeout + 20 ms after the
    # last command, whatever its phase against the checks (the 200 ms bound of issue 8).
    timeout, period = 0.15, 0.02
    w = Watchdog(timeout)
    w.command(last, 0.5)
    ticks = [k * period for k in range(1, 40)]
    first_zero = next(t for t in ticks if t > last and w.output(t)[0] == 0.0)
    assert first_zero - last <= timeout + period + 1e-12
    assert first_zero - last > timeout


def test_timeout_must_be_positive() -> None:
    with pytest.raises(ValueError, match="timeout"):
        Watchdog(0.0)
