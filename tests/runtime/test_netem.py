"""Emulated channel and link statistics of the v2v node."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from platoonlab.comms.channel import COL, LinkChannel, LinkParams, link_table
from platoonlab.comms.rng import run_seed
from platoonlab.config import GilbertElliott, load_config
from platoonlab.runtime.netem import LinkMonitor, Netem


def _model(**over: object) -> LinkParams:
    base = {
        "delay": 0.05,
        "jitter": None,
        "rate": None,
        "loss": 0.0,
        "loss_model": "bernoulli",
        "gilbert_elliott": None,
        "loss_params": None,
    }
    base.update(over)
    return LinkParams(**base)  # type: ignore[arg-type]


def test_beacon_is_released_exactly_after_the_delay() -> None:
    ch = Netem(LinkChannel(_model(), seed=0, link=0))
    assert ch.offer(1.0, "b")
    assert ch.release(1.0499) == []
    assert ch.release(1.05) == ["b"]


def test_bernoulli_loss_rate() -> None:
    # 20 000 Bernoulli(0.3) draws: the loss fraction is within 4 standard deviations
    # (sqrt(p (1 - p) / n) = 0.0032) of p.
    ch = Netem(LinkChannel(_model(loss=0.3), seed=1, link=0))
    lost = sum(not ch.offer(0.0, k) for k in range(20_000))
    assert lost / 20_000 == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / 20_000))


def test_gilbert_elliott_stationary_loss() -> None:
    # Stationary probability of the bad state p_gb / (p_gb + p_bg) (Gilbert 1960): with
    # loss 1 in bad and 0 in good, the long-run loss is 0.1 / (0.1 + 0.4) = 0.2.
    ge = GilbertElliott(p_gb=0.1, p_bg=0.4)
    ch = Netem(LinkChannel(_model(loss_model="gilbert-elliott", gilbert_elliott=ge), 2, 0))
    lost = sum(not ch.offer(0.0, k) for k in range(40_000))
    assert lost / 40_000 == pytest.approx(0.2, abs=0.02)


def test_link_override_wins(paper_path: Path) -> None:
    cfg = load_config(paper_path).replace({"comms.links": [{"from": 0, "to": 2, "delay": 0.2}]})
    assert LinkParams.between(cfg.comms, 0, 2).delay == 0.2
    assert LinkParams.between(cfg.comms, 1, 2).delay == 0.05


def test_the_emulated_link_and_the_simulated_link_merge_the_override_alike(
    paper_path: Path,
) -> None:
    # Random overrides of every field: the runtime's LinkParams and the simulator's row
    # (platoonlab.comms.channel.link_table) hold the same effective values on every link.
    rng = np.random.default_rng(3)
    for _ in range(20):
        over: dict[str, object] = {"from": 0, "to": 2}
        if rng.random() < 0.5:
            over["delay"] = float(rng.uniform(0.0, 0.3))
        if rng.random() < 0.5:
            over["rate"] = float(rng.uniform(1.0, 20.0))
        if rng.random() < 0.5:
            over["jitter"] = {"dist": "exponential", "mean": float(rng.uniform(0.001, 0.05))}
        if rng.random() < 0.5:
            over["loss_model"] = "gilbert-elliott"
            over["gilbert_elliott"] = {"p_gb": float(rng.uniform(0, 1)), "p_bg": 0.5}
        else:
            over["loss"] = float(rng.uniform(0.0, 0.9))
        cfg = load_config(paper_path).replace({"comms.links": [over], "comms.rate": 10.0})
        links = [(0, 2), (1, 2), (0, 1)]
        rows = link_table(cfg.comms, links, cfg.sim.dt)
        for k, ((j, i), row) in enumerate(zip(links, rows, strict=True)):
            lp = LinkParams.between(cfg.comms, j, i)
            np.testing.assert_array_equal(LinkChannel(lp, 0, k, cfg.sim.dt).row, row)
            assert row[COL["delay"]] == lp.delay
            assert row[COL["period"]] == pytest.approx(1.0 / lp.rate if lp.rate else cfg.sim.dt)
            mean = lp.jitter.mean if lp.jitter is not None else 0.0  # type: ignore[attr-defined]
            assert row[COL["jitter0"]] == mean
            assert row[COL["loss_model"]] == (lp.loss_model == "gilbert-elliott")
            ge = lp.gilbert_elliott
            p_gb = ge.p_gb if ge and lp.loss_model != "bernoulli" else lp.loss  # type: ignore[attr-defined]
            assert row[COL["loss0"]] == p_gb


def test_the_emulated_link_draws_what_the_simulated_link_draws() -> None:
    # Netem's n-th beacon on a link meets the fate of packet n of the same link (seed,
    # link index) in the simulator: both call the registered draw on the same arguments.
    from platoonlab.comms import models

    ge = GilbertElliott(p_gb=0.2, p_bg=0.3, loss_good=0.05, loss_bad=0.9)
    lp = _model(loss_model="gilbert-elliott", gilbert_elliott=ge)
    em = Netem(LinkChannel(lp, seed=11, link=3))
    fates = [em.offer(0.0, k) for k in range(2000)]
    draw = models.loss("gilbert-elliott").draw
    state = np.zeros(models.LOSS_STATE)
    par = np.array([0.2, 0.3, 0.05, 0.9, 0.0, 0.0])
    expected = [not draw(par, state, run_seed(11), 3, k, 0.0) for k in range(2000)]
    assert fates == expected
    assert 0.2 < 1 - np.mean(fates) < 0.7


def test_monitor_counts_sequence_gaps_and_netem_drops() -> None:
    mon = LinkMonitor(sender=0)
    for seq, delay in ((100, 0.001), (101, 0.003), (104, 0.002)):
        mon.arrived(seq, delay)
    mon.dropped()
    assert (mon.received, mon.lost) == (2, 3)
    assert mon.loss == pytest.approx(3 / 5)
    assert mon.delay_max == 0.003
