"""Loop statistics of the scheduler, and its fixed grid."""

from __future__ import annotations

import threading

import pytest

from platoonlab.runtime.scheduler import Scheduler, loop_stats


def test_loop_stats_of_known_periods() -> None:
    s = loop_stats("controller", 0.1, [0.1, 0.1, 0.13, 0.07])
    assert s.ticks == 4
    assert s.mean == pytest.approx(0.1)
    assert s.std == pytest.approx((2 * 0.03**2 / 4) ** 0.5)
    assert s.max_dev == pytest.approx(0.03)


def test_tasks_run_in_deadline_order_until_stopped() -> None:
    stop = threading.Event()
    calls: list[str] = []
    sched = Scheduler()

    def fast(_: int) -> None:
        calls.append("fast")
        if calls.count("fast") == 9:
            stop.set()

    sched.add("fast", 0.002, fast)
    sched.add("slow", 0.008, lambda _: calls.append("slow"))
    sched.run(stop)
    # Both start due at once; ties go to the task added first.
    assert calls.count("fast") == 9
    assert calls[:2] == ["fast", "slow"]
