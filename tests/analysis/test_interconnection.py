"""The whole-platoon interconnection against the closed forms and the MPF recursion."""

from __future__ import annotations

import numpy as np
import pytest
from analysis_configs import make_config
from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.frequency import h_l, hinf_h_l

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
