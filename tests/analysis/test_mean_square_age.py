"""Mean-square stability with the timeout fallback (platoonlab.analysis.mean_square_age).

Sources: the Markov jump linear system's mode-conditioned second moments and the
spectral-radius test (Costa, Fragoso and Marques, "Discrete-Time Markov Jump Linear
Systems", Springer 2005, ch. 3, Theorem 3.9); without loss the chain never leaves
``a = 0`` and ρ₂ is the sampled loop's ρ² (platoonlab.analysis.sampled); batch Monte-Carlo
second moments of :func:`platoonlab.sim.engine.run_batch` on the BD loop of
test_mean_square.py (its helper ``mc_growth``).
"""

from __future__ import annotations

import pytest
from sampled_cases import platform
from test_mean_square import AT_REST, KICK, bd, mc_growth

from platoonlab.analysis import mean_square_age as msa
from platoonlab.analysis.mean_square import (
    jump_system,
    mean_square,
    mean_square_or_reason,
    second_moment_radius,
    uniform,
)
from platoonlab.analysis.sampled import radius
from platoonlab.analysis.sampled_model import spec_of
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

# 2 Hz beacons, Δ = 0.05 s, 10 Hz controller: the held packet is 0.1..0.5 s old at the
# controller ticks, 0.6..1.0 s after one loss, so 0.55 s makes one loss in a row stale
# (K = 1 on every link: 2^5 = 32 age modes on BD's single block).
TIMEOUT = 0.55  # [s]


def test_without_loss_the_age_chain_is_the_sampled_loop() -> None:
    cfg = platform({"comms.timeout": 0.5})
    model = msa.age_model(cfg)
    nl = len(model.spec.links)
    ags = msa.age_system(model, [0.0] * nl)
    assert all(c.modes == 1 for c in ags.components)
    assert msa.radius(ags, [0.0] * nl) == pytest.approx(radius(spec_of(cfg)) ** 2, rel=1e-7)


def test_the_age_caps_follow_the_timeout() -> None:
    model = msa.age_model(bd(0.1).replace({"comms.timeout": TIMEOUT}))
    ags = msa.age_system(model, [1.0] * len(model.spec.links))
    assert set(ags.caps) == {1}
    longer = msa.age_model(bd(0.1).replace({"comms.timeout": 1.05}))
    assert set(msa.age_system(longer, [1.0] * len(longer.spec.links)).caps) == {2}
    # BD couples every link into one block; the held copies' own blocks carry one link each
    assert max(len(c.links) for c in ags.components) == len(model.spec.links)


def test_predecessor_topologies_split_into_small_blocks() -> None:
    # The paper's platform (MPF r = 2): 6^5 joint modes, but no block sees more than the
    # two links into one follower (36 modes).
    cfg = platform({"comms.timeout": 0.5, "comms.loss": 0.05})
    ms = mean_square(cfg, gains=False, full=False)
    assert ms.age_chain
    assert ms.modes == 36
    assert ms.stable


def test_prediction_without_timeout_is_refused() -> None:
    reason = mean_square_or_reason(platform({"comms.stale": "predict", "comms.loss": 0.1}))
    assert isinstance(reason, str)
    assert "without bound" in reason
    with pytest.raises(AnalysisError, match="without bound"):
        msa.age_model(platform({"comms.stale": "predict", "comms.loss": 0.1}))


def test_the_fallback_moves_the_bd_boundary() -> None:
    # Without the timeout BD at q = 0.2 is mean-square unstable (test_mean_square.py,
    # rho_2 = 1.035); the ACC fallback after one lost beacon stabilises it.
    cfg = bd(0.2).replace({"comms.timeout": TIMEOUT})
    js = jump_system(spec_of(cfg))
    assert second_moment_radius(js, uniform(js, 0.2)) > 1.0
    ms = mean_square(cfg, gains=False, full=False)
    assert ms.age_chain
    assert ms.second_moment_radius < 0.99


@pytest.mark.slow
def test_the_fallback_verdict_matches_monte_carlo() -> None:
    # Same loop, simulated: with the timeout the second moments decay, without it they grow.
    with_timeout = bd(0.2).replace({"comms.timeout": TIMEOUT})
    assert mean_square(with_timeout, gains=False, full=False).stable
    assert mc_growth(with_timeout) < 1.0
    assert mc_growth(bd(0.2)) > 1.0


# The paper's platform (MPF r = 2, 10 Hz beacons) with a fallback that is unstable on its
# own (ACC kp = 1.5, kv = 0: kv + kp h = 1.17 < tau kp = 1.35, Routh on tau s^3 + s^2 +
# (kv + kp h) s + kp) after one lost beacon (0.15 s): rare fallbacks decay, frequent ones
# grow, so the timeout creates a loss boundary where hold alone has none (predecessors only).
BAD_FALLBACK = {"fallback.kp": 1.5, "fallback.kv": 0.0, "comms.timeout": 0.15}


def mpf_fallback(loss: float) -> Config:
    return platform(
        {**AT_REST, "comms.rate": 10.0, **BAD_FALLBACK, "comms.loss": loss,
         "sim.duration": 100.0, "sim.stop_on_collision": False},
        segments=KICK,
    )  # fmt: skip


def test_an_unstable_fallback_gives_predecessor_topologies_a_loss_margin() -> None:
    model = msa.age_model(mpf_fallback(0.1))
    q_star = msa.age_loss_margin(model)
    assert 0.4 < q_star < 0.8
    assert mean_square(mpf_fallback(0.4), gains=False, full=False).stable
    assert not mean_square(mpf_fallback(0.8), gains=False, full=False).stable
    js = jump_system(model.spec)  # without the timeout: rho_2 = max(rho^2, q) < 1
    assert second_moment_radius(js, uniform(js, 0.8)) < 1.0


@pytest.mark.slow
@pytest.mark.parametrize(("loss", "grows"), [(0.4, False), (0.8, True)])
def test_the_unstable_fallback_boundary_matches_monte_carlo(loss: float, grows: bool) -> None:
    cfg = mpf_fallback(loss)
    assert mean_square(cfg, gains=False, full=False).stable is not grows
    growth = mc_growth(cfg)
    assert (growth > 1.0) is grows, growth


def test_prediction_with_a_timeout_is_analysed_and_loss_free_is_the_sampled_loop() -> None:
    # comms.stale = "predict" extrapolates over the loss-free age at a = 0: the lifted loop's.
    cfg = platform({"comms.timeout": 0.5, "comms.stale": "predict"})
    model = msa.age_model(cfg)
    nl = len(model.spec.links)
    free = msa.age_system(model, [0.0] * nl)
    assert msa.radius(free, [0.0] * nl) == pytest.approx(radius(spec_of(cfg)) ** 2, rel=1e-7)
    ms = mean_square(cfg.replace({"comms.loss": 0.3}), gains=False, full=False)
    assert ms.age_chain
    assert ms.vehicles is None  # no gains with prediction
    assert "prediction" in " ".join(ms.notes)
