"""Lane-aware range sensing and same-lane gaps (platoonlab.sumo.lanes), by hand-worked
cases of the design's rule (issue 18, item 3)."""

from __future__ import annotations

import numpy as np

from platoonlab.sumo.lanes import lane_ranges, leaders, same_lane_gaps

RANGE_MAX = 150.0
LENGTH = np.array([4.0, 4.0, 5.0, 4.0])


def _ranges(
    ahead: list[tuple[float, float] | None], lanes: list[int], p: list[float], v: list[float]
) -> tuple[np.ndarray, np.ndarray]:
    gap, rate = np.full(4, np.nan), np.full(4, np.nan)
    lane_ranges(
        ahead, np.array(lanes, dtype=np.int64), np.array(p), np.array(v), LENGTH,
        RANGE_MAX, gap, rate,
    )  # fmt: skip
    return gap, rate


def test_lane_zero_sees_sumo_leader_and_the_radar_reach() -> None:
    # the leader sees nothing (range max, rate 0); 1 sees an intruder 6 m ahead at 19 m/s;
    # 2 sees a vehicle 170 m ahead (beyond reach); 3 sees vehicle 2.
    gap, rate = _ranges(
        [None, (6.0, 19.0), (170.0, 10.0), (8.0, 20.0)], [0, 0, 0, 0],
        [100.0, 80.0, 60.0, 47.0], [20.0, 20.0, 21.0, 22.0],
    )  # fmt: skip
    np.testing.assert_array_equal(gap, [RANGE_MAX, 6.0, RANGE_MAX, 8.0])
    np.testing.assert_array_equal(rate, [0.0, -1.0, 0.0, -2.0])


def test_lane_one_tracks_the_lane_zero_vehicle_ahead_of_its_slot() -> None:
    # slot 2 is a joiner on lane 1, 15 m behind its slot; SUMO's leader on its lane (a
    # human 3 m ahead) is ignored: it tracks slot 1 (p 80, length 4) by geometry; slot 3
    # on lane 0 gets SUMO's leader (slot 1 through the open gap).
    gap, rate = _ranges(
        [None, (16.0, 20.0), (3.0, 5.0), (30.0, 20.0)], [0, 0, 1, 0],
        [100.0, 80.0, 46.0, 46.0], [20.0, 20.0, 21.0, 20.0],
    )  # fmt: skip
    assert gap[2] == 80.0 - 4.0 - 46.0
    assert rate[2] == -1.0
    assert (gap[3], rate[3]) == (30.0, 0.0)


def test_same_lane_gaps_skip_the_other_lane() -> None:
    # slot 2 beside slot 3 on lane 1: slot 3's physical predecessor is slot 1.
    lanes = np.array([0, 0, 1, 0], dtype=np.int64)
    p = np.array([100.0, 80.0, 50.0, 50.0])
    gaps = same_lane_gaps(p, LENGTH, lanes)
    assert np.isnan(gaps[0])
    assert np.isnan(gaps[2])  # nothing of the platoon ahead of it on lane 1
    assert gaps[1] == 16.0
    assert gaps[3] == 80.0 - 4.0 - 50.0


def test_leaders_undo_the_padding_and_look_up_speeds() -> None:
    var = 104
    got = {"v0": {var: ("", -1.0)}, "v1": {var: ("v0", 12.0)}, "v2": {var: ("cut", 7.0)}}
    seen = leaders(got, ["v0", "v1", "v2"], var, {"v0": 0.01}, {"v0": 20.0, "cut": 18.5})
    assert seen == [None, (12.01, 20.0), (7.0, 18.5)]
