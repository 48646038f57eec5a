"""Emulated channel and link statistics of the v2v node."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from platoonlab.config import GilbertElliott, load_config
from platoonlab.runtime.netem import LinkModel, LinkMonitor, Netem


def _model(**over: object) -> LinkModel:
    base = {
        "delay": 0.05,
        "jitter": None,
        "loss": 0.0,
        "loss_model": "bernoulli",
        "gilbert_elliott": None,
    }
    base.update(over)
    return LinkModel(**base)  # type: ignore[arg-type]


def test_beacon_is_released_exactly_after_the_delay() -> None:
    ch = Netem(_model(), np.random.default_rng(0))
    assert ch.offer(1.0, "b")
    assert ch.release(1.0499) == []
    assert ch.release(1.05) == ["b"]


def test_bernoulli_loss_rate() -> None:
    # 20 000 Bernoulli(0.3) draws: the loss fraction is within 4 standard deviations
    # (sqrt(p (1 - p) / n) = 0.0032) of p.
    ch = Netem(_model(loss=0.3), np.random.default_rng(1))
    lost = sum(not ch.offer(0.0, k) for k in range(20_000))
    assert lost / 20_000 == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / 20_000))


def test_gilbert_elliott_stationary_loss() -> None:
    # Stationary probability of the bad state p_gb / (p_gb + p_bg) (Gilbert 1960): with
    # loss 1 in bad and 0 in good, the long-run loss is 0.1 / (0.1 + 0.4) = 0.2.
    ge = GilbertElliott(p_gb=0.1, p_bg=0.4)
    ch = Netem(_model(loss_model="gilbert-elliott", gilbert_elliott=ge), np.random.default_rng(2))
    lost = sum(not ch.offer(0.0, k) for k in range(40_000))
    assert lost / 40_000 == pytest.approx(0.2, abs=0.02)


def test_link_override_wins(paper_path: Path) -> None:
    cfg = load_config(paper_path).replace({"comms.links": [{"from": 0, "to": 2, "delay": 0.2}]})
    assert LinkModel.of(cfg.comms, 0, 2).delay == 0.2
    assert LinkModel.of(cfg.comms, 1, 2).delay == 0.05


def test_monitor_counts_sequence_gaps_and_netem_drops() -> None:
    mon = LinkMonitor(sender=0)
    for seq, delay in ((100, 0.001), (101, 0.003), (104, 0.002)):
        mon.arrived(seq, delay)
    mon.dropped()
    assert (mon.received, mon.lost) == (2, 3)
    assert mon.loss == pytest.approx(3 / 5)
    assert mon.delay_max == 0.003
