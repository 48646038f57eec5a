"""Mean-square stability under Bernoulli loss with hold (platoonlab.analysis.mean_square).

Sources: the second-moment operator of a Markov jump linear system with i.i.d. modes and
its spectral-radius test (Costa, Fragoso and Marques, "Discrete-Time Markov Jump Linear
Systems", Springer 2005, Theorem 3.9); the reference values below are batch Monte-Carlo
second moments of :func:`platoonlab.sim.engine.run_batch` on the same linear loop
(tests/analysis/sampled_cases.py), every run with its own loss stream.
"""

from __future__ import annotations

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis.mean_square import (
    jump_system,
    loss_margin,
    mean_square,
    second_moment_radius,
    uniform,
)
from platoonlab.analysis.sampled import radius
from platoonlab.analysis.sampled_model import spec_of
from platoonlab.config import Config
from platoonlab.sim.engine import run_batch

# BD at 2 Hz beacons, every law x 19.2 (0.9935 of the upper gain margin 19.33): the one
# found where loss crosses the boundary (rho_2 = 0.979 at q = 0.05, 1.035 at q = 0.2).
BD_GAIN = 19.2
GAINS = {"kp": 0.1, "kv": 0.61, "ka": 0.41}  # table two_pf_parameters
AT_REST = {"sim.initial": {"speeds": [0.0] * 4}, "comms.rate": 2.0}
# Up and back to rest: no speed is left to turn a held position into a persistent error.
KICK = [
    {"kind": "step", "start": 1.0, "end": 2.0, "value": 0.1},
    {"kind": "step", "start": 2.0, "end": 3.0, "value": -0.1},
]


def bd(loss: float, duration: float = 100.0) -> Config:
    gains = {f"controller.{k}": v * BD_GAIN for k, v in GAINS.items()}
    return platform(
        {**AT_REST, **gains, "comms.loss": loss, "sim.duration": duration,
         "sim.stop_on_collision": False},
        segments=KICK,
        topology="bd",
    )  # fmt: skip


def mc_growth(cfg: Config, runs: int = 32) -> float:
    """E[Σ_i e_i²] (mean over runs) in the last fifth of the run against the fifth before."""
    res = run_batch([cfg] * runs, keep=True, seeds=list(range(1, runs + 1)))
    assert res.p is not None
    assert res.v is not None
    p, v = res.p, res.v
    h = np.array([veh.headway for veh in cfg.vehicles])
    e = p[:, :, :-1] - p[:, :, 1:] - h[None, None, 1:] * v[:, :, 1:]
    e = e - e[:, :1]  # at rest the constants cancel: the deviation from the start
    m = (e**2).sum(axis=2).mean(axis=0)
    n = m.size
    return float(m[4 * n // 5 :].mean() / m[3 * n // 5 : 4 * n // 5].mean())


def test_without_loss_the_second_moment_radius_is_rho_squared() -> None:
    spec = spec_of(platform(topology="bd"))
    js = jump_system(spec)
    assert second_moment_radius(js, uniform(js, 0.0)) == pytest.approx(radius(spec) ** 2, 1e-7)


def test_predecessor_topologies_stay_mean_square_stable_under_any_loss() -> None:
    # MPF (the paper's): block-triangular for every loss pattern, so rho_2 = max(rho^2, q).
    spec = spec_of(platform())
    js = jump_system(spec)
    rho2 = radius(spec) ** 2
    for q in (0.3, 0.9, 0.99):
        assert second_moment_radius(js, uniform(js, q)) == pytest.approx(max(rho2, q), abs=1e-6)
    assert loss_margin(js) == 1.0


def test_bd_loss_margin_lies_between_the_probed_losses() -> None:
    js = jump_system(spec_of(bd(0.0)))
    q_star = loss_margin(js)
    assert 0.05 < q_star < 0.2
    assert mean_square(bd(0.05)).stable
    assert not mean_square(bd(0.2)).stable


@pytest.mark.slow
@pytest.mark.parametrize(("loss", "grows"), [(0.02, False), (0.3, True)])
def test_mean_square_verdict_matches_monte_carlo_second_moments(loss: float, grows: bool) -> None:
    cfg = bd(loss)
    assert mean_square(cfg).stable is not grows
    growth = mc_growth(cfg)
    assert (growth > 1.0) is grows, growth


@pytest.mark.slow
def test_mpf_under_heavy_loss_decays_in_monte_carlo() -> None:
    cfg = platform(
        {**AT_REST, "comms.loss": 0.6, "sim.duration": 100.0, "sim.stop_on_collision": False},
        segments=KICK,
    )
    assert mean_square(cfg).stable
    assert mc_growth(cfg) < 1.0


def test_report_json_and_text_carry_the_mean_square_block() -> None:
    from platoonlab.analysis import analyze
    from platoonlab.analysis.sampled import with_sampled

    rep = with_sampled(analyze(platform({"comms.loss": 0.05})))
    block = rep.to_dict()["mean_square"]
    assert block["applies"] is True
    assert block["mean_square_stable"] is True
    assert block["loss"] == 0.05
    assert block["loss_margin"] == 1.0
    # E3/E2 = 1.475 > 1 without loss already (its sup at ω -> 0), E2/E1 <= 1 at every q
    assert block["ms_string_loss_margin"] == 0.0
    per = block["ms_string_loss_margins"]["per_vehicle"]
    assert per == [{"index": 2, "loss_margin": 1.0}, {"index": 3, "loss_margin": 0.0}]
    assert block["age_chain"] is False
    text = rep.render()
    assert "Mean square under Bernoulli loss" in text
    assert "largest uniform loss, MS string stable" in text
    other = with_sampled(analyze(platform({"comms.stale": "predict", "comms.loss": 0.05})))
    assert other.to_dict()["mean_square"]["applies"] is False
    assert "predict" in other.to_dict()["mean_square"]["reason"]
