"""Exact H_l(jω) and its H∞ norm: closed-form values, the paper's table, Padé, Xiao et al."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from pade_reference import pade_delay, polyval_asc

from platoonlab.analysis.frequency import h_l, hinf_h_l
from platoonlab.analysis.margins import loop_stability

PAPER = {"tau": 0.9, "kp": 0.1, "kv": 0.61, "ka": 0.41, "h": 0.78, "delay": 0.05}

gain = st.floats(0.05, 3.0)
params = st.fixed_dictionaries(
    {
        "tau": st.floats(0.05, 2.0),
        "kp": gain,
        "kv": gain,
        "ka": st.floats(0.0, 2.0),
        "h": st.floats(0.0, 3.0),
        "delay": st.floats(0.0, 0.5),
    }
)


@settings(max_examples=60, deadline=None)
@given(p=params, r=st.integers(1, 5), data=st.data())
def test_h_l_at_zero_frequency_is_one_over_r(
    p: dict[str, float], r: int, data: st.DataObject
) -> None:
    # eq. transfer_function_H at s = 0: kp / (r kp) = 1/r for every l.
    l = data.draw(st.integers(1, r))  # noqa: E741
    assert abs(h_l(0.0, r=r, l=l, **p)) == pytest.approx(1.0 / r, rel=1e-12)


def test_paper_table_meets_the_string_specification() -> None:
    # Fig. two_pf_sim_string_stability: |H_1| and |H_2| do not exceed 1/r = 0.5 (r = 2).
    peak = hinf_h_l(r=2, l=np.array([1, 2]), **PAPER)
    assert np.all(peak.norm <= 0.5 + 1e-12)
    # The sup is the ω -> 0 value 1/r itself (|H_l(0)| = 1/r), so both margins are 0.
    assert peak.norm == pytest.approx([0.5, 0.5], abs=1e-12)
    assert np.all(peak.omega == 0.0)


def test_first_follower_of_the_paper_exceeds_its_bound() -> None:
    # Vehicle 1 of the paper has r_1 = 1: a dense brute-force grid (2e5 points) gives the
    # reference sup |H_1(jω)| = 1.07957 at ω = 0.2188 rad/s.
    w = np.geomspace(1e-3, 1e2, 200_001)
    ref = np.abs(h_l(w, r=1, l=1, **PAPER))
    peak = hinf_h_l(r=1, l=1, **PAPER)
    assert float(peak.norm) == pytest.approx(ref.max(), abs=1e-6)
    assert float(peak.omega) == pytest.approx(w[ref.argmax()], rel=1e-3)
    assert float(peak.norm) > 1.0


@settings(max_examples=25, deadline=None)
@given(p=params, r=st.integers(1, 4))
def test_hinf_matches_a_brute_force_grid_to_1e_4(p: dict[str, float], r: int) -> None:
    # Reference: the max over 2e5 log-spaced frequencies plus ω = 0 (closed form, no Padé).
    # The refined norm may not be below it by more than 1e-4 and must be the value of
    # |H_l| at the reported peak frequency (so it is not above the true sup either).
    # Only internally stable loops have a meaningful H∞ norm.
    assume(bool(loop_stability(r=r, **p).stable))
    w = np.geomspace(1e-4, 1e3, 200_001)
    ls = np.arange(1, r + 1)
    peak = hinf_h_l(r=r, l=ls, **p)
    for k, l in enumerate(ls):  # noqa: E741
        ref = max(np.abs(h_l(w, r=r, l=l, **p)).max(), 1.0 / r)
        assert peak.norm[k] >= ref - 1e-4 * max(1.0, ref)
        at_peak = abs(h_l(peak.omega[k], r=r, l=l, **p))
        # Near a resonance of height M the denominator of H_l cancels to ~1/M of its terms,
        # so two evaluations of |H_l| at one ω differ by ~M eps (a loop of tau = 0.99999,
        # kp = kv = 1 has M = 2e5: 1.1e-11 relative); 50 M eps bounds it.
        rel = max(1e-12, 50 * np.finfo(float).eps * float(peak.norm[k]))
        assert peak.norm[k] == pytest.approx(at_peak, rel=rel)


def test_hinf_broadcasts_over_gain_sets() -> None:
    kp = np.linspace(0.05, 0.5, 7)[:, None]
    kv = np.linspace(0.2, 1.5, 5)[None, :]
    batch = hinf_h_l(tau=0.9, kp=kp, kv=kv, ka=0.41, h=0.78, delay=0.05, r=2, l=2)
    assert batch.norm.shape == (7, 5)
    one = hinf_h_l(tau=0.9, kp=kp[3, 0], kv=kv[0, 2], ka=0.41, h=0.78, delay=0.05, r=2, l=2)
    assert batch.norm[3, 2] == pytest.approx(float(one.norm), rel=1e-12)


@pytest.mark.parametrize(("tau", "delay"), [(0.5, 0.1), (0.3, 0.2)])
def test_xiao_darbha_gao_headway_bound_is_where_the_exact_norm_crosses_1(
    tau: float, delay: float
) -> None:
    # Xiao, Darbha and Gao (2008/2011): with ka = 0 and r = 1 string stability
    # (||H_1||∞ <= 1) is possible for some gains iff h >= 2 (tau + Δ). Search a wide
    # (kp, kv) grid with the exact norm: none below the bound, some just above it.
    h_xdg = 2 * (tau + delay)
    kp = np.geomspace(1e-3, 10, 50)[:, None]
    kv = np.geomspace(1e-3, 10, 50)[None, :]

    def best(h: float) -> float:
        peak = hinf_h_l(tau=tau, kp=kp, kv=kv, ka=0.0, h=h, delay=delay, r=1, l=1)
        stable = loop_stability(tau=tau, kp=kp, kv=kv, ka=0.0, h=h, delay=delay, r=1).stable
        return float(np.where(stable, peak.norm, np.inf).min())

    assert best(0.95 * h_xdg) > 1 + 1e-6
    assert best(1.05 * h_xdg) <= 1 + 1e-9


def test_pade_frequency_response_converges_to_the_exact_one() -> None:
    # Replacing e^{-jωΔ} in eq. transfer_function_H by its [n/n] Padé approximant: the
    # error on 0.01..10 rad/s falls fast with n (Padé error ~ (ωΔ)^{2n+1}).
    p = {**PAPER, "delay": 0.4}
    w = np.geomspace(1e-2, 10, 400)
    s = 1j * w
    exact = h_l(w, r=2, l=1, **p)
    errors = []
    for n in (1, 2, 4, 6, 8):
        num, den = pade_delay(n, p["delay"])
        e = polyval_asc(num, s) / polyval_asc(den, s)
        q = p["ka"] * s**2 + (p["kv"] - p["kp"] * p["h"]) * s + p["kp"]
        c = p["kv"] + p["kp"] * p["h"]
        approx = e * q / (p["tau"] * s**3 + s**2 + 2 * e * (p["ka"] * s**2 + c * s + p["kp"]))
        errors.append(float(np.abs(approx - exact).max()))
    assert all(b < a for a, b in itertools.pairwise(errors))
    assert errors[-1] < 1e-9
    assert errors[0] > 1e-4  # the first-order approximant is visibly off: the test can fail


def test_grid_reaches_peaks_above_1e3_rad_s() -> None:
    # A fast lag (tau = 1e-4 s) with a 1 ms delay resonates near ω ≈ π/Δ: 1 + r ka e^{-jωΔ}
    # nearly vanishes at e^{-jωΔ} = -1. Reference: max over 2e6 log points up to 1e6 rad/s
    # gives 3.33262 at 2855 rad/s; a grid stopping at 1e3 rad/s would report 1.
    p = {"tau": 1e-4, "kp": 1.0, "kv": 2.0, "ka": 0.8, "h": 0.5, "delay": 0.001}
    assert bool(loop_stability(r=1, **p).stable)
    w = np.geomspace(1e-3, 1e6, 2_000_001)
    ref = np.abs(h_l(w, r=1, l=1, **p)).max()
    peak = hinf_h_l(r=1, l=1, **p)
    assert float(peak.norm) == pytest.approx(ref, rel=1e-6)
    assert float(peak.omega) == pytest.approx(2855.1, rel=1e-3)
