"""Lane-aware range sensing and same-lane gaps (platoonlab.sumo.lanes), by hand-worked
cases of the design's rule (issue 18, item 3)."""

from __future__ import annotations

import numpy as np

from platoonlab.maneuver.plan import RANGE_MAX
from platoonlab.sumo.lanes import Seen, lane_ranges, leaders

LENGTH = np.array([4.0, 4.0, 5.0, 4.0])


def _ranges(
    ahead: list[tuple[float, float] | None],
    lanes: list[int],
    p: list[float],
    v: list[float],
    joiner: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    gap, rate = np.full(4, np.nan), np.full(4, np.nan)
    tracks = np.zeros(4, dtype=np.bool_)
    if joiner is not None:
        tracks[joiner] = True
    seen = [None if x is None else Seen(x[0], x[1], "x") for x in ahead]
    lane_ranges(
        seen, np.array(lanes, dtype=np.int64), tracks, np.array(p), np.array(v), LENGTH,
        gap, rate,
    )  # fmt: skip
    return gap, rate


def test_lane_zero_sees_sumo_leader_and_nothing_is_range_max() -> None:
    # the leader sees nothing (range max, rate 0); 1 sees an intruder 6 m ahead at 19 m/s;
    # 2 a vehicle 170 m ahead (the native engine reads any distance); 3 sees vehicle 2.
    gap, rate = _ranges(
        [None, (6.0, 19.0), (170.0, 10.0), (8.0, 20.0)], [0, 0, 0, 0],
        [100.0, 80.0, 60.0, 47.0], [20.0, 20.0, 21.0, 22.0],
    )  # fmt: skip
    np.testing.assert_array_equal(gap, [RANGE_MAX, 6.0, 170.0, 8.0])
    np.testing.assert_array_equal(rate, [0.0, -1.0, -11.0, -2.0])


def test_lane_one_tracks_the_lane_zero_vehicle_ahead_of_its_slot() -> None:
    # slot 2 is a joiner on lane 1, 15 m behind its slot; SUMO's leader on its lane (a
    # human 3 m ahead) is ignored: it tracks slot 1 (p 80, length 4) by geometry; slot 3
    # on lane 0 gets SUMO's leader (slot 1 through the open gap).
    args = (
        [None, (16.0, 20.0), (3.0, 5.0), (30.0, 20.0)], [0, 0, 1, 0],
        [100.0, 80.0, 46.0, 46.0], [20.0, 20.0, 21.0, 20.0],
    )  # fmt: skip
    gap, rate = _ranges(*args, joiner=2)
    assert gap[2] == 80.0 - 4.0 - 46.0
    assert rate[2] == -1.0
    assert (gap[3], rate[3]) == (30.0, 0.0)
    # a leaver on lane 1 (not tracking) senses SUMO's leader on its lane
    gap, rate = _ranges(*args)
    assert (gap[2], rate[2]) == (3.0, -16.0)


def test_leaders_undo_the_padding_and_look_up_speeds() -> None:
    var = 104
    got = {"v0": {var: ("", -1.0)}, "v1": {var: ("v0", 12.0)}, "v2": {var: ("cut", 7.0)}}
    seen = leaders(got, ["v0", "v1", "v2"], var, {"v0": 0.01}, {"v0": 20.0, "cut": 18.5})
    assert seen == [None, Seen(12.01, 20.0, "v0"), Seen(7.0, 18.5, "cut")]
