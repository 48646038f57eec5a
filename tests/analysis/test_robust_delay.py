"""The sufficient time-varying-delay test (platoonlab.analysis.robust_delay)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from analysis_configs import make_config

from platoonlab.analysis.assess import analyze
from platoonlab.analysis.interconnection import build
from platoonlab.analysis.platoon_stability import stability
from platoonlab.analysis.render import render
from platoonlab.analysis.robust_delay import DELAY_TOL, robust_delay, robust_delay_or_reason
from platoonlab.analysis.robust_delay_loop import gamma, small_gain, structure
from platoonlab.analysis.robust_gain import entry_peaks
from platoonlab.analysis.sampled import with_sampled
from platoonlab.config import load_config

ROOT = Path(__file__).resolve().parents[2]


def test_scalar_closed_form() -> None:
    """x' = -k x(t - τ(t)), τ ∈ [0, δ]: the uncertainty sees T = -k s/(s + k), whose H∞
    norm is k (ω -> ∞), so the test certifies δ < 1/k (Kao and Rantzer 2007's small-gain
    bound; by hand). The sharp bound for arbitrary τ(t) is 3/(2k) (Myshkis; Yorke 1970),
    the constant-delay margin π/(2k): the certificate lies below both."""
    k = 2.0

    def t(w: np.ndarray) -> np.ndarray:
        s = 1j * np.asarray(w)
        return (-k * s / (s + k))[..., None, None]

    grid = np.geomspace(1e-4, 1e3, 701)
    limit = t(np.full(4, 1e6))
    n = entry_peaks(t, 1, grid, limit)
    assert n.norm[0, 0] == pytest.approx(k, rel=1e-6)
    delta = 1.0 / n.norm[0, 0]  # the largest certified δ
    assert delta == pytest.approx(1.0 / k)
    assert delta < 1.5 / k < math.pi / (2 * k)
    assert n.radius(np.array([gamma(0.0, 0.99 * delta)])) < 1.0
    assert n.radius(np.array([gamma(0.0, 1.01 * delta)])) > 1.0


def test_gamma_bound() -> None:
    """Cauchy-Schwarz bound of the module docstring: b for [0, b], sqrt(max(-a, b)(b - a))."""
    assert gamma(0.0, 0.3) == pytest.approx(0.3)
    assert gamma(-0.1, 0.1) == pytest.approx(math.sqrt(0.1 * 0.2))
    assert gamma(0.0, 0.0) == 0.0


def test_paper_uniform_certificate_below_exact_margin() -> None:
    """A constant uniform delay is one admissible variation: the certified Δ̄ with the own
    states varying too lies below the exact constant-delay margin 1.1539 s (the report's)."""
    cfg = load_config(ROOT / "examples" / "paper_tpf.toml")
    margin = 1.1539151891295922
    r = robust_delay(cfg, True, margin)
    assert r.certified
    assert r.certified_delta_max_uniform is not None
    assert cfg.delay < r.certified_delta_max_uniform < margin
    # predecessor-only links close no loop: every link age up to the search is certified
    assert r.certified_delta_max == math.inf
    assert r.to_dict()["sufficient_only"] is True


def test_unstable_nominal_is_not_certified() -> None:
    cfg = load_config(ROOT / "examples" / "paper_tpf.toml")
    r = robust_delay(cfg, False, 0.0)
    assert not r.certified
    assert r.certified_delta_max is None


def test_predict_is_a_reason() -> None:
    cfg = load_config(ROOT / "examples" / "paper_tpf.toml").replace({"comms.stale": "predict"})
    reason = robust_delay_or_reason(cfg, True, 1.0)
    assert isinstance(reason, str)
    assert "predict" in reason


def test_bd_certificate_is_finite_and_below_the_exact_margin() -> None:
    """BD with the paper's gains (tests/analysis/analysis_configs.py): its links close loops,
    so their certified age bound is finite. A constant uniform delay is one admissible
    variation, so the certificate with the own states varying too lies below the exact
    constant-delay margin (0.829 s, platoon_stability); letting only the links vary
    certifies more (fewer blocks vary). Values of this commit: 0.349 s and 0.702 s."""
    cfg = make_config(n=4, topology="bd")
    exact = stability(build(cfg))
    assert exact.stable
    assert exact.delay_margin == pytest.approx(0.829, abs=1e-3)
    r = robust_delay(cfg, exact.stable, exact.delay_margin)
    assert r.certified
    links, uniform = r.certified_delta_max, r.certified_delta_max_uniform
    assert links is not None
    assert uniform is not None
    assert math.isfinite(links)
    assert cfg.delay < uniform < links < exact.delay_margin
    assert r.to_dict()["certified_delta_max"] == pytest.approx(links)
    # the bisection's edge: certified just below, not just above
    st = structure(cfg)
    assert small_gain(st, links) < 1.0 < small_gain(st, links + 2 * DELAY_TOL)


def test_text_report_says_sufficient_and_json_marks_the_search_limit() -> None:
    """The text report prints the block in three lines naming the test sufficient; a bound
    certified up to the search limit is written as that limit with a flag, not as null
    (null: nothing certified)."""
    cfg = load_config(ROOT / "examples" / "paper_tpf.toml")
    rep = with_sampled(analyze(cfg))
    text = render(rep)
    lines = [ln for ln in text.splitlines() if "Time-varying delay" in ln]
    assert lines == ["Time-varying delay (SUFFICIENT test only): certified"]
    assert "largest certified: links >= 1.154 s (searched)" in text
    block = rep.to_dict()["robust_delay"]
    assert block["certified_to_search_limit"] is True
    assert block["certified_delta_max"] == pytest.approx(block["searched_to"])
    unstable = robust_delay(cfg, False, 0.0)
    assert "NOT certified, which proves nothing" in unstable.summary()[0]
    assert unstable.to_dict()["certified_delta_max"] is None
