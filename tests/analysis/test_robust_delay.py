"""The sufficient time-varying-delay test (platoonlab.analysis.robust_delay)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from analysis_configs import make_config
from hypothesis import given, settings
from hypothesis import strategies as hs

from platoonlab.analysis.assess import analyze
from platoonlab.analysis.interconnection import build
from platoonlab.analysis.platoon_stability import stability
from platoonlab.analysis.render import render
from platoonlab.analysis.robust_delay import DELAY_TOL, robust_delay, robust_delay_or_reason
from platoonlab.analysis.robust_delay_loop import gamma, small_gain, structure
from platoonlab.analysis.robust_gain import entry_peaks
from platoonlab.analysis.sampled import with_sampled
from platoonlab.comms.channel import COL, LinkChannel, LinkParams
from platoonlab.config import Config, load_config
from platoonlab.step.stages import EPS, next_tick

ROOT = Path(__file__).resolve().parents[2]
TOY = f"{Path(__file__).resolve().parent / 'switching_jitter.py'}:switching"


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


def kernel_ages(config: Config, seconds: float) -> np.ndarray:
    """The age [s] of the packet link 1 -> 2 holds at every step, by the rules of the
    simulator's beacon path (src/platoonlab/sim/kernel.py, stage 2): send when
    ``t >= next_send - EPS dt`` (next tick from its index), the packet's delay from the
    link's registered draw (:class:`platoonlab.comms.channel.LinkChannel`, the same draw as
    the engine's), delivery once ``arrival <= t + EPS dt`` (a delay rounded up to whole
    steps), the newest packet kept."""
    dt = config.sim.dt
    params = LinkParams.between(config.comms, 1, 2)
    channel = LinkChannel(params, seed=config.comms.seed, link=0, dt=dt)
    period = float(params.row(dt)[COL["period"]])
    flying: list[tuple[float, int, float]] = []  # (arrival, seq, send time)
    next_send, seq, newest, held = 0.0, 0, -1, math.nan
    ages = []
    for k in range(round(seconds / dt)):
        t = k * dt
        if t >= next_send - EPS * dt:
            flying.append((t + channel.delay(seq), seq, t))
            seq += 1
            next_send = next_tick(next_send, period)
        for item in [f for f in flying if f[0] <= t + EPS * dt]:
            flying.remove(item)
            if item[1] > newest:
                newest, held = item[1], item[2]
        ages.append(t - held)
    return np.array(ages)


@settings(max_examples=25, deadline=None)
@given(
    delay=hs.floats(0.0, 0.3),
    rate=hs.sampled_from([None, 7.0, 10.0, 30.0]),
    jitter=hs.sampled_from(["uniform", "normal", "switching"]),
    size=hs.floats(0.001, 0.3),
    seed=hs.integers(0, 1000),
)
def test_the_simulators_packet_ages_lie_in_the_analysed_interval(
    delay: float, rate: float | None, jitter: str, size: float, seed: int
) -> None:
    """Every age the beacon path produces lies in [delta_min, delta_max] of the analysis
    (jitter bounds, delays rounded up to whole dt, the longest gap between send ticks).
    The exponential is left out: its span (10 means) is exceeded with probability 4.5e-5
    per packet, which the report's note says."""
    jit: dict[str, Any] = {
        "uniform": {"dist": "uniform", "max": size},
        "normal": {"dist": "normal", "std": size / 6},
        "switching": {"dist": TOY, "extra": size, "dwell": -3.0},
    }[jitter]
    comms: dict[str, Any] = {"delay": delay, "jitter": jit, "seed": seed}
    if rate is not None:
        comms["rate"] = rate
    cfg = make_config(n=3, topology="bd", delay=delay).replace({"comms": comms})
    ages = kernel_ages(cfg, 60.0)[200:]  # after the first packets arrived
    st = structure(cfg)
    assert np.all(ages >= st.delay_min - 1e-9)
    assert np.all(ages <= st.delay_max + 1e-9)
