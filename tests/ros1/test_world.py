"""The test world's robot model against closed forms (eq. ``vehicel_model``)."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from platoonlab.model.lag import lag_step as zoh_step
from platoonlab.model.lag import zoh_coefficients
from platoonlab.ros1 import convert, world


def test_first_order_lag_step_response() -> None:
    # tau v' + v = v_c from rest: v = v_c (1 - e^(-t/tau)), s = v_c (t - tau (1 - e^(-t/tau))).
    tau, vc, t = 0.9, 0.5, 2.0
    v, s = world.lag_step(0.0, vc, tau, t)
    e = math.exp(-t / tau)
    assert v == pytest.approx(vc * (1 - e), rel=1e-14)
    assert s == pytest.approx(vc * (t - tau * (1 - e)), rel=1e-14)


def test_steps_compose_exactly() -> None:
    # Exact discretisation: 100 steps of 10 ms are one step of 1 s.
    v, s = 0.2, 0.0
    for _ in range(100):
        v, ds = world.lag_step(v, 0.7, 0.9, 0.01)
        s += ds
    v1, s1 = world.lag_step(0.2, 0.7, 0.9, 1.0)
    assert (v, s) == pytest.approx((v1, s1), rel=1e-12)


def test_straight_line_and_spin_in_place() -> None:
    r = world.Robot(x=-0.6, tau=0.9, length=0.0)
    r.cmd_v = 0.5
    r.step(1.0)
    assert r.y == 0.0
    assert r.heading == 0.0
    assert r.x == pytest.approx(-0.6 + world.lag_step(0.0, 0.5, 0.9, 1.0)[1])
    assert r.a == pytest.approx((0.5 - r.v) / 0.9)
    spin = world.Robot(x=0.0, tau=0.2, length=0.0)
    spin.cmd_w = 1.0  # rad/s, no forward speed: the wheels turn opposite
    for _ in range(500):
        spin.step(0.01)
    assert (spin.x, spin.y, spin.v) == pytest.approx((0.0, 0.0, 0.0), abs=1e-12)
    # Heading after 5 s of w = 1 through the wheels' lag: 5 - tau (1 - e^(-5/tau)).
    assert spin.heading == pytest.approx(5.0 - 0.2 * (1 - math.exp(-25.0)), rel=1e-9)


def test_speed_commanded_robot_is_the_third_order_lag() -> None:
    # v_ref = integral of u, and tau v' + v = v_ref  <=>  tau a' + a = u (eq. vehicel_model).
    tau, dt, u = 0.9, 0.001, 0.2
    r = world.Robot(x=0.0, tau=tau, length=0.0)
    p3 = v3 = a3 = 0.0
    c = [float(x[0]) for x in zoh_coefficients(np.array([tau]), dt)]
    for k in range(3000):
        r.cmd_v = u * (k + 0.5) * dt  # the ramp's mean over the step
        r.step(dt)
        p3, v3, a3 = zoh_step(p3, v3, a3, u, *c)
    assert r.v == pytest.approx(v3, abs=1e-6)
    assert r.x == pytest.approx(p3, abs=1e-6)


def test_scan_of_the_robot_ahead_reads_back_its_distance() -> None:
    rng = random.Random(0)
    ranges = world.scan_ranges(0.8, world.WIDTH, 0.0, rng)
    inc = 2 * math.pi / world.RAYS
    got = convert.front_range(-math.pi, inc, ranges, world.RANGE_MIN, world.RANGE_MAX)
    assert got == pytest.approx(0.8, abs=1e-12)
    assert all(math.isinf(r) for r in world.scan_ranges(-1.0, world.WIDTH, 0.0, rng))
    # Only rays within the face's width hit: atan(0.2 / 0.8) = 14 deg each side.
    hits = sum(math.isfinite(r) for r in ranges)
    assert hits == 2 * int(math.degrees(math.atan(0.2 / 0.8))) + 1
