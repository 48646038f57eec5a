"""ROS-side conversions: front sector of a LaserScan, odometry along the line, Twist speed."""

from __future__ import annotations

import math

import pytest

from platoonlab.ros1 import convert

RAYS = 360
INC = 2 * math.pi / RAYS


def flat_face(distance: float, width: float = 0.4, angle_min: float = -math.pi) -> list[float]:
    """Rays of a LIDAR ``distance`` behind a flat face: ``distance / cos(phi)`` where it hits."""
    out = []
    for k in range(RAYS):
        phi = angle_min + k * INC
        hit = math.cos(phi) > 0 and abs(distance * math.tan(phi)) <= width / 2
        out.append(distance / math.cos(phi) if hit else math.inf)
    return out


@pytest.mark.parametrize("reduce", ["median", "min"])
def test_flat_face_gives_its_distance_exactly(reduce: str) -> None:
    # Every ray r = D / cos(phi) projects to r cos(phi) = D (closed form of a plane).
    r = convert.front_range(-math.pi, INC, flat_face(0.8), 0.15, 12.0, reduce=reduce)
    assert r == pytest.approx(0.8, abs=1e-12)


def test_rays_outside_the_sector_are_ignored() -> None:
    ranges = flat_face(2.0)
    ranges[RAYS // 2 + 45] = 0.3  # a wall at +45 deg, nearer than the robot ahead
    assert convert.front_range(-math.pi, INC, ranges, 0.15, 12.0) == pytest.approx(2.0)
    wide = convert.front_range(-math.pi, INC, ranges, 0.15, 12.0, width=math.pi, reduce="min")
    assert wide == pytest.approx(0.3 * math.cos(math.radians(45)))


def test_backwards_lidar_sector_wraps_around_pi() -> None:
    # A LIDAR mounted backwards sees the robot ahead at pi of its own frame: the same rays
    # indexed from angle_min = 0, so the face spans the sector around pi = -pi.
    ranges = flat_face(1.25)
    got = convert.front_range(0.0, INC, ranges, 0.15, 12.0, center=math.pi)
    assert got == pytest.approx(1.25, abs=1e-12)
    assert math.isnan(convert.front_range(0.0, INC, ranges, 0.15, 12.0, center=0.0))


def test_invalid_rays_and_empty_sector() -> None:
    ranges = flat_face(1.0)
    front = RAYS // 2
    ranges[front] = math.nan
    ranges[front + 1] = 0.05  # below range_min (REP 117)
    ranges[front - 1] = 99.0  # beyond range_max
    assert convert.front_range(-math.pi, INC, ranges, 0.15, 12.0) == pytest.approx(1.0)
    assert math.isnan(convert.front_range(-math.pi, INC, [math.inf] * RAYS, 0.15, 12.0))


def test_median_rejects_one_outlier_min_does_not() -> None:
    ranges = flat_face(1.0)
    ranges[RAYS // 2] = 0.5  # one spurious return
    assert convert.front_range(-math.pi, INC, ranges, 0.15, 12.0) == pytest.approx(1.0)
    assert convert.front_range(-math.pi, INC, ranges, 0.15, 12.0, reduce="min") == 0.5


def test_twist_speed_is_finite_and_clamped() -> None:
    assert convert.twist_speed(math.nan, 1.0) == 0.0
    assert convert.twist_speed(math.inf, None) == 0.0
    assert convert.twist_speed(1.7, 1.0) == 1.0
    assert convert.twist_speed(-0.3, 1.0) == 0.0
    assert convert.twist_speed(-0.3, 1.0, allow_reverse=True) == -0.3
    assert convert.twist_speed(-3.0, 1.0, allow_reverse=True) == -1.0
    assert convert.twist_speed(0.42, 1.0) == 0.42


def test_yaw_of_a_quaternion() -> None:
    half = math.radians(30) / 2  # rotation of 30 deg about z: (0, 0, sin, cos) of half angle
    assert convert.yaw(0.0, 0.0, math.sin(half), math.cos(half)) == pytest.approx(math.pi / 6)
    assert convert.yaw(0.0, 0.0, 0.0, 1.0) == 0.0


def test_progress_is_along_the_first_heading() -> None:
    line = convert.LineFrame()
    assert line.progress(1.0, 2.0, math.pi / 2) == 0.0  # the first pose is the origin
    assert line.progress(1.0, 2.5, math.pi / 2) == pytest.approx(0.5)
    assert line.progress(1.3, 2.5, math.pi / 2) == pytest.approx(0.5)  # lateral: no progress
    assert line.progress(1.0, 1.5, math.pi / 2) == pytest.approx(-0.5)


def test_stamp_ns() -> None:
    assert convert.stamp_ns(1_700_000_000, 123) == 1_700_000_000_000_000_123
