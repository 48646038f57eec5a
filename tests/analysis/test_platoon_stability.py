"""Exact whole-platoon internal stability against closed forms, Padé and known cases."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_configs import make_config
from hypothesis import assume, example, given, settings
from hypothesis import strategies as st
from pade_reference import pade_platoon_roots

from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import parse

loops = st.fixed_dictionaries(
    {
        "tau": st.floats(0.1, 2.0),
        "kp": st.floats(0.05, 2.0),
        "kv": st.floats(0.0, 2.0),
        "ka": st.floats(0.0, 1.5),
        "h": st.floats(0.0, 2.0),
        "delay": st.floats(0.0, 1.0),
    }
)


@settings(max_examples=30, deadline=None)
@given(p=loops, r=st.integers(1, 3))
# Vehicles 2 and 3 share one loop: a defective pencil eigenvalue, u^H B v = 0 (was 0/0).
@example(
    p={
        "tau": 0.31341475668555013,
        "kp": 1.5,
        "kv": 1.0224419956697486,
        "ka": 0.31341475668555013,
        "h": 0.0,
        "delay": 0.0,
    },
    r=2,
)
def test_platoon_stability_is_the_closed_form_of_every_r_i(p: dict[str, float], r: int) -> None:
    # Predecessor-only loops are triangular: det M = Π M_ii, so the platoon's exact margin
    # and verdict are those of the scalar closed forms for r_i = 1..r.
    cfg = make_config(n=r + 2, r=r, **p)
    st_ = stability(ic_.build(cfg))
    closed = [loop_stability(r=k, **p) for k in range(1, r + 1)]
    margin = min(float(c.delay_margin) for c in closed)
    assert st_.delay_margin == pytest.approx(margin, rel=1e-7, abs=1e-9)
    assume(all(abs(p["delay"] - float(c.delay_margin)) > 1e-6 for c in closed))
    assert st_.stable == all(bool(c.stable) for c in closed)


def test_heterogeneous_mpf_margin_is_the_smallest_own_loop() -> None:
    overrides = (
        {"index": 2, "tau": 0.4, "kv": 1.2},
        {"index": 3, "headway": 1.5, "ka": 0.1},
    )
    cfg = make_config(n=4, r=2, vehicles=overrides)
    st_ = stability(ic_.build(cfg))
    own = []
    for i in range(1, 4):
        v = cfg.vehicles[i]
        g = v.gains
        own.append(
            float(
                loop_stability(
                    tau=v.tau,
                    kp=g.kp,
                    kv=g.kv,
                    ka=g.ka,
                    h=v.headway,
                    delay=0.05,
                    r=min(2, i),  # type: ignore[attr-defined]
                ).delay_margin
            )
        )
    assert st_.delay_margin == pytest.approx(min(own), rel=1e-7)


@pytest.mark.parametrize(("topology", "own"), [("bd", True), ("bdl", True), ("bd", False)])
def test_bidirectional_margin_agrees_with_pade(topology: str, own: bool) -> None:
    # Second method for a loop that is not triangular: the rightmost root of the Padé(6)
    # polynomial matrix det(D(Δs) A(s) + N(Δs) B(s)) (block companion) must be in the left
    # half-plane just below the exact margin and in the right half-plane just above it.
    cfg = make_config(n=5, topology=topology, kp=0.5, kv=1.0, ka=0.3, h=0.5, own=own)
    ic = ic_.build(cfg)
    st_ = stability(ic, delay=0.0)
    assert st_.rhp_at_zero == 0
    margin = st_.delay_margin
    assert np.isfinite(margin)
    assert pade_platoon_roots(ic, 6, 0.98 * margin).real.max() < 0
    assert pade_platoon_roots(ic, 6, 1.02 * margin).real.max() > 0
    assert stability(ic, delay=0.98 * margin).stable
    assert not stability(ic, delay=1.02 * margin).stable


def test_undelayed_own_states_make_predecessor_following_delay_independent() -> None:
    # delay_own_state = false on MPF: M(s) is lower triangular with delay-free diagonal.
    cfg = make_config(n=4, r=2, own=False, delay=3.0)
    st_ = stability(ic_.build(cfg))
    assert st_.stable
    assert np.isinf(st_.delay_margin)
    assert st_.crossings == ()


def test_a_follower_without_a_path_to_the_leader_is_not_asymptotically_stable() -> None:
    # Explicit topology: 1 listens to 2 and 2 to 1; neither hears the leader, so M(0) is a
    # singular Laplacian (a root at s = 0 for every Δ).
    cfg = parse(
        {
            "platoon": {"vehicles": 3, "topology": "explicit", "neighbors": {"1": [2], "2": [1]}},
            "vehicle": {"tau": 0.5},
            "spacing": {"headway": 0.5, "standstill": 1.0},
            "controller": {"kind": "linear", "kp": 0.5, "kv": 1.0, "ka": 0.2},
            "sim": {"duration": 1.0, "dt": 0.01},
        }
    )
    st_ = stability(ic_.build(cfg))
    assert st_.root_at_origin
    assert not st_.stable
    assert st_.stable_intervals(10.0) == ()
    assert st_.delay_margin == 0.0


def test_stability_switches_are_counted() -> None:
    # A 1x1 loop (s^3 + 2.38 s^2 + 1.01 s + 1.72) + e^{-Δs} (0.43 s^2 + 0.38 s - 0.40),
    # found by search, is stable at Δ = 0, loses stability at Δ ≈ 2.43 s (a pair crosses
    # at ω ≈ 1.062 rad/s), regains it at Δ ≈ 7.57 s (a pair returns at ω ≈ 0.699 rad/s)
    # and loses it again at Δ ≈ 2.43 + 2π/1.062 ≈ 8.35 s. Reference: the sign of the
    # rightmost root of the Padé(12) polynomial at each Δ.
    a = np.array([1.72, 1.01, 2.38, 1.0])
    b = np.array([-0.40, 0.38, 0.43, 0.0])
    ic = ic_.Interconnection(
        a=a[None, None, :],
        b=b[None, None, :],
        a0=np.zeros((1, 4)),
        b0=np.zeros((1, 4)),
        headway=np.zeros(1),
        delay=0.0,
    )
    st0 = stability(ic)
    assert st0.delay_margin == pytest.approx(2.4335, abs=1e-3)
    assert sorted(c.direction for c in st0.crossings) == [-1, 1]
    # Stable on [0, 2.4335) and (7.5713, 2.4335 + 2π/1.0621): counted through 20 s.
    ivs = st0.stable_intervals(20.0)
    assert len(ivs) == 2
    np.testing.assert_allclose(ivs, [(0.0, 2.4335), (7.5713, 8.3497)], atol=1e-3)
    for delay, stable in [(1.0, True), (2.0, True), (5.0, False), (7.9, True), (10.0, False)]:
        assert stability(ic, delay=delay).stable is stable
        assert bool(pade_platoon_roots(ic, 12, delay).real.max() < 0) is stable


@st.composite
def topologies(draw: st.DrawFn) -> dict[str, list[int]]:
    """Random neighbour sets of 4 vehicles; every follower hears at least one vehicle."""
    out = {}
    for i in range(1, 4):
        others = [j for j in range(4) if j != i]
        out[str(i)] = draw(st.lists(st.sampled_from(others), min_size=1, max_size=3, unique=True))
    return out


@settings(max_examples=25, deadline=None)
@given(
    nbrs=topologies(),
    p=loops,
    own=st.booleans(),
    delay=st.floats(0.0, 1.0),
)
def test_random_topology_verdict_agrees_with_pade(
    nbrs: dict[str, list[int]], p: dict[str, float], own: bool, delay: float
) -> None:
    # Any topology, either delay_own_state: the exact verdict at Δ against the sign of the
    # rightmost root of the Padé(8) polynomial matrix (skipped within 1e-4 of the axis, and
    # for Δ < 1e-3 where Padé is degenerate, replaced by Δ = 0).
    delay = 0.0 if delay < 1e-3 else delay
    cfg = parse(
        {
            "platoon": {"vehicles": 4, "topology": "explicit", "neighbors": nbrs},
            "vehicle": {"tau": p["tau"]},
            "spacing": {"headway": p["h"], "standstill": 1.0},
            "controller": {
                "kind": "linear",
                "kp": p["kp"],
                "kv": p["kv"],
                "ka": p["ka"],
                "delay_own_state": own,
            },
            "comms": {"delay": delay},
            "sim": {"duration": 1.0, "dt": 0.01},
        }
    )
    ic = ic_.build(cfg)
    exact = stability(ic)
    assume(not exact.root_at_origin)
    rightmost = pade_platoon_roots(ic, 8, delay).real.max()
    assume(abs(rightmost) > 1e-4)
    assert exact.stable == (rightmost < 0)


def test_a_ring_of_followers_crosses_with_distinct_phases() -> None:
    # Found by the property above: 1 hears 3 and the leader, 2 hears 1, 3 hears 2. At
    # ω ≈ 1.456 rad/s two pencil eigenvalues reach |z| = 1 together with different
    # phases, i.e. two different crossing delays; counting them as one missed the first
    # destabilisation. Reference: Padé(8..16) all give a root at 0.3497 + 1.094j for
    # Δ = 1 s (converged to 1e-12).
    cfg = parse(
        {
            "platoon": {
                "vehicles": 4,
                "topology": "explicit",
                "neighbors": {"1": [3, 0], "2": [1], "3": [2]},
            },
            "vehicle": {"tau": 0.75},
            "spacing": {"headway": 0.0, "standstill": 1.0},
            "controller": {"kind": "linear", "kp": 0.25, "kv": 1.0, "ka": 0.375},
            "comms": {"delay": 1.0},
            "sim": {"duration": 1.0, "dt": 0.01},
        }
    )
    ic = ic_.build(cfg)
    st_ = stability(ic)
    assert not st_.stable
    rightmost = pade_platoon_roots(ic, 12, 1.0)
    assert rightmost.real.max() == pytest.approx(0.349714, abs=1e-5)
    margin = st_.delay_margin
    assert pade_platoon_roots(ic, 10, 0.98 * margin).real.max() < 0
    assert pade_platoon_roots(ic, 10, 1.02 * margin).real.max() > 0
