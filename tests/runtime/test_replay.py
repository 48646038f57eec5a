"""The replay window: fresh and new only, and no message drives it into a lasting state."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.runtime.replay import ReplayWindow

KE = "platoon/p/vehicle/1/state"
S = 10**9  # 1 s in ns
T0 = 1_700_000_000 * S


def test_fresh_new_messages_pass_and_duplicates_fail() -> None:
    w = ReplayWindow(freshness=2.0)
    assert w.accept(KE, 1, 1, T0, T0)
    assert w.accept(KE, 1, 2, T0, T0)
    assert not w.accept(KE, 1, 1, T0, T0 + S)  # a replay within the window
    assert w.accept(KE, 2, 1, T0, T0 + S)  # a new boot counts from 1 again
    assert w.accept("platoon/p/vehicle/2/state", 1, 1, T0, T0)  # per key expression


def test_stale_and_future_stamps_fail() -> None:
    w = ReplayWindow(freshness=2.0)
    assert not w.accept(KE, 1, 1, T0 - 3 * S, T0)
    assert not w.accept(KE, 1, 2, T0 + 3 * S, T0)


def test_seq_2_64_minus_1_does_not_blind_the_receiver() -> None:
    # Issue 13: after one beacon with seq 2^64 - 1 every real one counted as a replay.
    w = ReplayWindow(freshness=2.0)
    assert w.accept(KE, 9, 2**64 - 1, T0, T0)
    assert all(w.accept(KE, 9, k, T0 + k, T0 + k) for k in range(1, 100))


def test_capacity_bounds_memory_and_recovers() -> None:
    w = ReplayWindow(freshness=1.0, capacity=10)
    assert all(w.accept(KE, 1, k, T0, T0) for k in range(10))
    assert not w.accept(KE, 1, 10, T0, T0)  # full
    assert w.accept(KE, 1, 11, T0 + 2 * S, T0 + 2 * S)  # the old ones expired
    assert w.remembered(KE) == 1


messages = st.lists(
    st.tuples(
        st.integers(0, 3),  # boot
        st.integers(0, 2**64 - 1) | st.integers(0, 20),  # seq
        st.integers(-5 * S, 5 * S),  # stamp - now
        st.integers(0, S // 2),  # the clock advances
    ),
    max_size=60,
)


@settings(max_examples=200, deadline=None)
@given(messages)
def test_no_identity_is_accepted_twice_while_fresh(msgs: list[tuple[int, int, int, int]]) -> None:
    w = ReplayWindow(freshness=2.0)
    now = T0
    accepted: dict[tuple[int, int], int] = {}
    for boot, seq, offset, step in msgs:
        now += step
        if w.accept(KE, boot, seq, now + offset, now):
            assert abs(offset) <= 2 * S
            prev = accepted.get((boot, seq))
            # A second acceptance is only possible once the first one could not be fresh.
            assert prev is None or now - prev > 2 * S
            accepted[(boot, seq)] = now + offset
        assert w.remembered(KE) <= w.capacity


@settings(max_examples=200, deadline=None)
@given(messages, st.integers(0, 2**64 - 1))
def test_whatever_came_before_a_new_message_is_accepted_after_the_window(
    msgs: list[tuple[int, int, int, int]], seq: int
) -> None:
    w = ReplayWindow(freshness=2.0, capacity=16)
    now = T0
    for boot, s, offset, step in msgs:
        now += step
        w.accept(KE, boot, s, now + offset, now)
    later = now + 5 * S  # more than twice the freshness after the last message
    assert w.accept(KE, 0, seq, later, later)
