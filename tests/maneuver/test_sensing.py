"""Lane-aware gaps and the intruder's timeline (closed-form cases)."""

from __future__ import annotations

import numpy as np
import pytest

from platoonlab.maneuver import traffic as tr
from platoonlab.maneuver.plan import RANGE_MAX, Intruder
from platoonlab.maneuver.sensing import NOBODY, lane_gaps


def test_gaps_are_to_the_nearest_vehicle_ahead_in_the_own_lane() -> None:
    # slots 0..3 (3 is a joiner in lane 1 tracking its slot), then an intruder in lane 0
    p = np.array([100.0, 90.0, 80.0, 70.0, 95.0])
    v = np.array([10.0, 10.0, 9.0, 11.0, 8.0])
    length = np.array([4.0, 4.0, 4.0, 4.0, 4.5])
    lanes = np.array([0, 0, 0, 1, 0])
    tracks = np.array([False, False, False, True, False])
    g = lane_gaps(p, v, length, lanes, 4, tracks)
    assert list(g.ahead) == [NOBODY, 4, 1, NOBODY, 0]
    np.testing.assert_allclose(g.physical, [np.nan, 0.5, 6.0, np.nan, 1.0])
    # the leader sees nothing; 1 sees the intruder; the joiner its slot's vehicle ahead (2)
    np.testing.assert_allclose(g.sensed, [RANGE_MAX, 0.5, 6.0, 6.0])
    np.testing.assert_allclose(g.rate, [0.0, -2.0, 1.0, -2.0])


def test_a_vehicle_off_the_road_is_in_no_gap() -> None:
    p = np.array([10.0, 0.0, 5.0])
    lanes = np.array([0, 0, -1])
    g = lane_gaps(p, np.zeros(3), np.zeros(3), lanes, 2, np.zeros(3, dtype=np.bool_))
    assert list(g.ahead) == [NOBODY, 0, NOBODY]
    assert g.sensed[1] == 10.0


def test_the_intruder_timeline() -> None:
    car = Intruder(0, 2, start=5.0, lane_change=2.0, accel=-1.0, brake=1.5, stay=3.0, length=4.5)
    assert [tr.lane(car, t) for t in (4.9, 5.0, 6.9, 7.0, 11.9, 12.0)] == [-1, 1, 1, 0, 0, 1]
    assert [tr.command(car, t) for t in (6.9, 7.0, 8.4, 8.5)] == [0.0, -1.0, -1.0, 0.0]
    assert car.exit == pytest.approx(12.0)
    # its centre in the middle of a 10 m gap in front of a follower at 0 m
    assert tr.spawn(car, 0.0, 20.0, 10.0) == (7.25, 20.0)
