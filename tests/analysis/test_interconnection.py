"""The whole-platoon interconnection against the closed forms and a Padé second method."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pade_reference import pade_platoon_roots

from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.frequency import h_l, hinf_h_l
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import Config, parse


def make_config(
    *,
    n: int,
    topology: str = "mpf",
    r: int | None = None,
    tau: float = 0.9,
    kp: float = 0.1,
    kv: float = 0.61,
    ka: float = 0.41,
    h: float = 0.78,
    delay: float = 0.05,
    own: bool = True,
    vehicles: tuple[dict[str, Any], ...] = (),
) -> Config:
    platoon: dict[str, Any] = {"vehicles": n, "topology": topology}
    if r is not None:
        platoon["predecessors"] = r
    return parse(
        {
            "platoon": platoon,
            "vehicle": {"tau": tau},
            "spacing": {"headway": h, "standstill": 0.6},
            "controller": {"kind": "linear", "kp": kp, "kv": kv, "ka": ka, "delay_own_state": own},
            "comms": {"delay": delay},
            "sim": {"duration": 10.0, "dt": 0.01},
            "vehicles": list(vehicles),
        }
    )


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


@settings(max_examples=40, deadline=None)
@given(p=loops, r=st.integers(1, 3), extra=st.integers(1, 2), w=st.floats(1e-3, 50.0))
def test_coupling_is_the_closed_form_h_l_on_homogeneous_mpf(
    p: dict[str, float], r: int, extra: int, w: float
) -> None:
    # eq. transfer_function_H is -M_ij/M_ii of the interconnection built from the law of
    # control/linear.py, for each follower with its own r_i = min(r, i).
    cfg = make_config(n=r + extra + 1, r=r, **p)
    coupling = ic_.build(cfg).coupling(np.array([w]))[0]
    for i in range(1, cfg.n):
        r_i = min(r, i)
        for j in range(cfg.n):
            expect = h_l(w, r=r_i, l=i - j, **p) if 1 <= i - j <= r_i else 0.0
            assert coupling[i, j] == pytest.approx(expect, rel=1e-9, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(p=loops, r=st.integers(1, 3))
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


def test_pf_spacing_ratio_is_h_1() -> None:
    # PF, homogeneous: E_i = (1 - (1 + h s) H) P_{i-1}, so E_i/E_{i-1} = P_{i-1}/P_{i-2} = H_1
    # (eq. transfer_function_H with r = 1) for every i >= 2.
    p = {"tau": 0.5, "kp": 0.4, "kv": 0.9, "ka": 0.2, "h": 0.8, "delay": 0.1}
    cfg = make_config(n=5, topology="pf", **p)
    norms = ic_.string_norms(ic_.build(cfg))
    ref = float(hinf_h_l(r=1, l=1, **p).norm)
    assert norms.spacing.norm == pytest.approx([ref] * 3, rel=1e-6)
    w = np.geomspace(0.01, 10, 50)
    resp = ic_.frequency_response(cfg, w)
    np.testing.assert_allclose(resp.spacing_ratio[:, 1], h_l(w, r=1, l=1, **p), rtol=1e-9)


def test_positions_follow_the_mpf_recursion() -> None:
    # P_i = Σ_{l=1..r_i} H_l P_{i-l} (eq. transfer_function_H), vehicle by vehicle.
    p = {"tau": 0.9, "kp": 0.1, "kv": 0.61, "ka": 0.41, "h": 0.78, "delay": 0.05}
    cfg = make_config(n=5, r=2, **p)
    w = np.geomspace(0.01, 10, 40)
    resp = ic_.frequency_response(cfg, w)
    pos = [np.ones_like(w, dtype=complex)]
    for i in range(1, 5):
        r_i = min(2, i)
        pos.append(sum(h_l(w, r=r_i, l=k, **p) * pos[i - k] for k in range(1, r_i + 1)))
    np.testing.assert_allclose(resp.positions, np.array(pos[1:]).T, rtol=1e-10)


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
    for delay, stable in [(1.0, True), (2.0, True), (5.0, False), (7.9, True), (10.0, False)]:
        assert stability(ic, delay=delay).stable is stable
        assert bool(pade_platoon_roots(ic, 12, delay).real.max() < 0) is stable
