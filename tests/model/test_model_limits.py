"""The vehicle model: exact ZOH step response, dt-independence, convergence, limits."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))

import itertools

from simcases import make

from platoonlab.model import advance, coefficient_vector, limit_command, zoh_coefficients
from platoonlab.sim import simulate

TAU = 0.9  # s, the paper's powertrain lag (table two_pf_parameters)


def closed_form_step(t: np.ndarray, tau: float) -> tuple[np.ndarray, ...]:
    """Unit step of tau a' + a = u from rest (eq. vehicel_model):
    a = 1 - e^{-t/τ}, v = t - τ(1 - e^{-t/τ}), p = t²/2 - τ t + τ²(1 - e^{-t/τ})."""
    e = np.exp(-t / tau)
    return t**2 / 2 - tau * t + tau**2 * (1 - e), t - tau * (1 - e), 1 - e


def leader_step(dt: float) -> object:
    return simulate(
        make(
            {"sim.dt": dt, "sim.duration": 10.0, "vehicle.allow_reverse": True},
            segments=[{"kind": "step", "start": 0.0, "value": 1.0}],
        )
    )


@pytest.mark.parametrize("dt", [0.01, 0.1, 0.25])
def test_single_vehicle_step_matches_closed_form_at_grid_points(dt: float) -> None:
    res = leader_step(dt)
    p, v, a = closed_form_step(res.t, TAU)
    np.testing.assert_allclose(res.a[:, 0], a, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.v[:, 0], v, rtol=0, atol=1e-11)
    np.testing.assert_allclose(res.p[:, 0], p, rtol=0, atol=1e-10)


def test_zoh_step_response_does_not_depend_on_dt() -> None:
    fine, coarse = leader_step(0.01), leader_step(0.5)
    idx = np.arange(0, len(fine.t), 50)
    np.testing.assert_allclose(coarse.p[:, 0], fine.p[idx, 0], rtol=1e-12, atol=1e-12)


def test_closed_loop_converges_first_order_as_dt_shrinks() -> None:
    # The law is sampled and held over dt (ZOH), so the follower's trajectory converges to
    # the continuous-time one as O(dt): halving dt halves the error.
    def follower_p(dt: float) -> float:
        res = simulate(make({"sim.dt": dt, "sim.duration": 20.0}))
        return float(res.p[-1, 3])

    ref = follower_p(0.00125)
    errors = [abs(follower_p(dt) - ref) for dt in (0.04, 0.02, 0.01)]
    assert errors[0] > errors[1] > errors[2] > 0
    for big, small in itertools.pairwise(errors):
        assert 1.6 < big / small < 2.6


def test_coefficient_vector_is_zoh_coefficients_and_identity_at_zero() -> None:
    c = coefficient_vector(np.array([0.5, 0.9]), 0.01)
    ref = zoh_coefficients(np.array([0.5, 0.9]), 0.01)
    np.testing.assert_allclose(c, np.stack(ref, axis=-1), rtol=1e-15)
    np.testing.assert_array_equal(coefficient_vector(0.9, 0.0), [1, 0, 0, 0, 0, 0, 0])


def test_limit_command_applies_jerk_then_range() -> None:
    assert limit_command(5.0, 0.0, -3.0, 2.0, np.inf) == 2.0
    assert limit_command(5.0, 0.0, -3.0, 2.0, 0.5) == 0.5
    assert limit_command(-5.0, 1.0, -3.0, 2.0, 0.5) == 0.5
    assert limit_command(-5.0, -2.8, -3.0, 2.0, 0.5) == -3.0


def test_advance_no_reverse_stops_and_stays() -> None:
    c = coefficient_vector(TAU, 0.1)
    p, v, a, _u, stopped = advance(10.0, 0.01, -1.0, -1.0, c, np.inf, False, False)
    assert (v, a, stopped) == (0.0, 0.0, True)
    assert p >= 10.0
    p2, v2, a2, _, stopped2 = advance(p, 0.0, 0.0, -1.0, c, np.inf, False, True)
    assert (p2, v2, a2, stopped2) == (p, 0.0, 0.0, True)
    _, v3, _, _, stopped3 = advance(p, 0.0, 0.0, 1.0, c, np.inf, False, True)
    assert v3 > 0
    assert not stopped3
    _, v4, _, _, _ = advance(10.0, 0.01, -1.0, -1.0, c, np.inf, True, False)
    assert v4 < 0


def test_advance_caps_speed() -> None:
    c = coefficient_vector(TAU, 0.1)
    _, v, a, _u, _ = advance(0.0, 9.99, 1.0, 2.0, c, 10.0, False, False)
    assert v == 10.0
    assert a <= 0.0
    _, _, _, u2, _ = advance(0.0, 10.0, 0.0, 2.0, c, 10.0, False, False)
    assert u2 == 0.0


def test_platoon_respects_accel_limits_and_does_not_reverse() -> None:
    res = simulate(
        make(
            {"vehicle.accel_limits": [-0.15, 0.08], "sim.stop_on_collision": False},
        )
    )
    assert res.u.min() >= -0.15 - 1e-15
    assert res.u.max() <= 0.08 + 1e-15
    assert res.a.min() >= -0.15 - 1e-12
    assert res.a.max() <= 0.08 + 1e-12
    assert res.v.min() >= 0.0


def test_jerk_limit_bounds_command_changes() -> None:
    res = simulate(make({"lowlevel.jerk_limit": 0.5}))
    du = np.abs(np.diff(res.u, axis=0))
    assert du.max() <= 0.5 * 0.01 + 1e-12
    unlimited = simulate(make())
    assert np.abs(np.diff(unlimited.u, axis=0)).max() > 0.5 * 0.01


# --------------------------------------------------------------------------- non-finite
INF = float("inf")
NAN = float("nan")


@pytest.mark.parametrize("u", [NAN, INF, -INF])
def test_a_non_finite_command_brakes_within_the_jerk_and_acceleration_limits(u: float) -> None:
    # Issue 13: NaN went through the clamp to the adapter. Now the hardest braking the jerk
    # limit allows from the previous output (0.5 - 0.1), inside [lo, hi].
    assert limit_command(u, 0.5, -2.0, 2.0, 0.1) == pytest.approx(0.4)
    assert limit_command(u, -1.95, -2.0, 2.0, 0.1) == -2.0  # clipped to lo


@pytest.mark.parametrize("u", [NAN, INF, -INF])
def test_a_non_finite_command_without_limits_is_still_finite(u: float) -> None:
    assert limit_command(u, 0.5, -3.0, 2.0, INF) == -3.0  # no jerk limit: lo
    assert limit_command(u, 0.5, -INF, INF, INF) == 0.0  # no limit at all: neither way
    assert limit_command(u, NAN, -INF, INF, 0.1) == 0.0


def test_finite_commands_are_limited_as_before() -> None:
    cases = itertools.product([-5.0, -0.3, 0.0, 0.2, 7.0], [-1.0, 0.0, 1.5], [0.05, INF])
    for u, prev, du in cases:
        expected = min(max(u, prev - du), prev + du)
        expected = min(max(expected, -2.0), 1.0)
        assert limit_command(u, prev, -2.0, 1.0, du) == expected
