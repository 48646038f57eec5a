"""Empirical string stability against the exact frequency response (time vs frequency domain).

The synthetic platoon (the paper's, table two_pf_parameters, Δ = 0.05 s) is driven by a
broadband leader (white acceleration, stationary), so the Welch H1 estimate of
|E_i/E_{i-1}|(jω) must reproduce the exact ratio from the analysis package
(analysis.interconnection.frequency_response, eq. transfer_function_H with e^{-jωΔ})
wherever the data are coherent.
"""

from __future__ import annotations

import numpy as np
from synth_platoon import platoon

from platoonlab.analysis.interconnection import frequency_response
from platoonlab.config import Config
from platoonlab.experiment.stability import MIN_COHERENCE, spacing_ratios


def _spacing(paper: Config, seed: int, duration: float) -> np.ndarray:
    rng = np.random.default_rng(seed)
    truth = platoon(paper, duration=duration, dt=0.02, leader=lambda t: rng.normal(0, 0.1, t.size))
    h = np.array([v.headway for v in paper.vehicles])
    d = np.array([v.standstill for v in paper.vehicles])
    return truth.gap - (h * truth.v + d)


def test_welch_ratio_matches_the_exact_spacing_ratio(paper: Config) -> None:
    emp = spacing_ratios(_spacing(paper, 0, 200.0), 0.02)
    exact = np.abs(frequency_response(paper, emp.omega).spacing_ratio)
    # From 1 rad/s: 20-s Welch segments resolve 0.31 rad/s, too coarse below for E_3/E_2.
    band = (emp.omega >= 1.0) & (emp.omega <= 10.0)
    assert (emp.coherence[band] > 0.95).all()
    np.testing.assert_allclose(emp.ratio[band], exact[band], rtol=0.08)
    # and the peak over trusted frequencies stays below 1: the paper's design is string stable
    assert (emp.peak(MIN_COHERENCE) < 1.0).all()


def test_ratio_grid_stops_at_omega_max(paper: Config) -> None:
    emp = spacing_ratios(_spacing(paper, 1, 60.0), 0.02, omega_max=3.0)
    assert emp.omega.max() <= 3.0
    assert emp.ratio.shape == (emp.omega.size, paper.n - 2)


def test_transient_record_of_the_papers_scenario(paper: Config) -> None:
    # A real run is a few transients (step, dip, sines: synth_platoon.leader_accel), not a
    # stationary process; with each segment's trend removed the ratio still follows the
    # exact one to 20 % below 4 rad/s, where the leader's profile has its energy (the
    # stationary test above holds 8 % over the whole band).
    truth = platoon(paper, duration=60.0, dt=0.02)
    h = np.array([v.headway for v in paper.vehicles])
    d = np.array([v.standstill for v in paper.vehicles])
    emp = spacing_ratios(truth.gap - (h * truth.v + d), 0.02)
    exact = np.abs(frequency_response(paper, emp.omega).spacing_ratio)
    band = (emp.omega >= 0.5) & (emp.omega <= 4.0) & (emp.coherence[:, 0] > 0.9)
    assert band.sum() >= 6
    np.testing.assert_allclose(emp.ratio[band, 0], exact[band, 0], rtol=0.2)
