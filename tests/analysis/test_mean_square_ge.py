"""Mean-square stability under Gilbert-Elliott loss (platoonlab.analysis.mean_square_ge).

Sources: the Markov jump linear system's second-moment operator with mode-conditioned
moments (Costa, Fragoso and Marques, "Discrete-Time Markov Jump Linear Systems", Springer
2005, ch. 3, Markov case, Theorem 3.9); a chain whose two states lose alike is i.i.d.
Bernoulli loss (tests/analysis/test_mean_square.py's operator); batch Monte-Carlo second
moments of :func:`platoonlab.sim.engine.run_batch` on the BD loop of test_mean_square.py.
"""

from __future__ import annotations

from typing import Any

import pytest
from sampled_cases import platform
from test_mean_square import bd, mc_growth

from platoonlab.analysis.mean_square import (
    LOSS_TOL,
    ge_chains,
    jump_system,
    mean_square,
    second_moment_radius,
    uniform,
)
from platoonlab.analysis.mean_square_ge import MAX_GE_LINKS, GELink, markov_radius, p_gb_margin
from platoonlab.analysis.sampled_model import spec_of
from platoonlab.config import Config
from platoonlab.errors import AnalysisError


def ge(cfg: Config, p_gb: float, p_bg: float, good: float = 0.0, bad: float = 1.0) -> Config:
    table: dict[str, Any] = {"p_gb": p_gb, "p_bg": p_bg, "loss_good": good, "loss_bad": bad}
    return cfg.replace({"comms.loss": 0.0, "comms.loss_model": "gilbert-elliott",
                        "comms.gilbert_elliott": table})  # fmt: skip


@pytest.mark.slow
def test_a_chain_that_loses_alike_in_both_states_is_bernoulli() -> None:
    spec = spec_of(platform(topology="bd"))
    js = jump_system(spec)
    links = range(len(spec.links))
    for q in (0.1, 0.6):
        chains = {m: GELink(0.3, 0.2, q, q) for m in links}
        assert markov_radius(js, [0.0] * len(spec.links), chains) == pytest.approx(
            second_moment_radius(js, uniform(js, q)), rel=1e-8
        )


@pytest.mark.slow
def test_config_chains_and_report_block() -> None:
    cfg = ge(platform(topology="bd"), 0.1, 0.4)
    chains = ge_chains(cfg)
    assert set(chains) == set(range(len(spec_of(cfg).links)))
    assert chains[0].stationary_loss == pytest.approx(0.2)  # 0.1 / (0.1 + 0.4)
    ms = mean_square(cfg)
    block = ms.to_dict()
    assert block["loss_model"] == "gilbert-elliott"
    assert block["markov_modes"] == 2 ** len(chains)
    assert block["loss"] == pytest.approx(0.2)
    assert block["loss_margin"] is None
    assert block["ms_string_stable"] is None


def test_too_many_chains_are_refused_with_the_cut_off() -> None:
    js = jump_system(spec_of(platform(topology="bd")))
    chains = {m: GELink(0.1, 0.5, 0.0, 1.0) for m in range(MAX_GE_LINKS + 1)}
    with pytest.raises(AnalysisError, match="modes"):
        markov_radius(js, [0.0] * (MAX_GE_LINKS + 1), chains)


# BD at 2 Hz beacons, gains x 19.2 (test_mean_square.py), every packet of the bad state lost.
# Stable side: bursts of mean length 2 (p_bg = 0.5), p_gb = 0.02: rho_2 = 0.968, the runs
# decay (0.10 per 20 s). Unstable side: p_gb = 0.3, p_bg = 0.9: rho_2 = 1.0603 per 0.5 s
# hyperperiod, predicted growth 1.0603^40 = 10.4 per 20 s; the 32 runs measured 11.7.
# Not used: p_gb = 0.3, p_bg = 0.5 gives rho_2 = 1.0049, a predicted growth of only
# 1.0049^40 = 1.21 per 20 s; the runs measured 0.63. Just above 1 the second moment can
# grow through rare long bursts alone (the almost-sure exponent is at most log(rho_2) / 2
# and may be negative), which 32 runs over 100 s need not sample, and the loop's slow
# modes (0.9935 of its gain margin) still decay over the first 60 s: no contradiction,
# and not a case a finite batch can decide.
@pytest.mark.slow
@pytest.mark.parametrize(("p_gb", "p_bg", "grows"), [(0.02, 0.5, False), (0.3, 0.9, True)])
def test_markov_verdict_matches_monte_carlo_second_moments(
    p_gb: float, p_bg: float, grows: bool
) -> None:
    cfg = ge(bd(0.0), p_gb, p_bg)
    assert mean_square(cfg).stable is not grows
    growth = mc_growth(cfg)
    assert (growth > 1.0) is grows, growth


@pytest.mark.slow
def test_p_gb_margin_lies_between_the_probed_chains() -> None:
    # The same BD loop with p_bg = 0.5 and the bad state losing everything: p_gb = 0.02 is
    # stable (rho_2 = 0.968, decays in Monte-Carlo above), p_gb = 0.3 is not (1.0049).
    cfg = ge(bd(0.0), 0.1, 0.5)
    spec = spec_of(cfg)
    js = jump_system(spec)
    chains = ge_chains(cfg)
    bern = [0.0] * len(spec.links)
    x = p_gb_margin(js, bern, chains)
    assert 0.02 < x < 0.3
    below = {m: GELink(x - 2 * LOSS_TOL, 0.5, 0.0, 1.0) for m in chains}
    above = {m: GELink(x + 2 * LOSS_TOL, 0.5, 0.0, 1.0) for m in chains}
    assert markov_radius(js, bern, below) < 1.0 < markov_radius(js, bern, above)
    assert mean_square(cfg).to_dict()["ge_p_gb_margin"] == pytest.approx(x)


def test_a_stable_chain_with_no_bad_state_has_the_whole_range() -> None:
    # Both states lose nothing: the loop is the loss-free one whatever p_gb (rho_2 = rho^2).
    spec = spec_of(platform(topology="bd"))
    js = jump_system(spec)
    chains = {0: GELink(0.1, 0.5, 0.0, 0.0)}
    assert p_gb_margin(js, [0.0] * len(spec.links), chains) == 1.0
