"""The registered channel models: the distance-dependent loss against its closed form, and
every model's draw equal between the simulator's row and the runtime's link."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))

from simcases import make

from platoonlab.comms import models
from platoonlab.comms.channel import COL, LinkChannel, LinkParams, link_row
from platoonlab.comms.distance import reception
from platoonlab.config import CommsSection
from platoonlab.errors import ConfigError
from platoonlab.sim import simulate


@pytest.mark.parametrize(
    ("x", "p_rx"),
    # Killat & Hartenstein (2009), eq. 6 with m = 3: exp(-3x^2)(1 + 3x^2 + 4.5x^4), by hand:
    # x = 1/4: e^-0.1875 * 1.205078 = 0.999045; x = 1/2: e^-0.75 * 2.03125 = 0.959495;
    # x = 1: e^-3 * 8.5 = 0.423190; x = 2: e^-12 * 85 = 5.2226e-4.
    [(0.0, 1.0), (0.25, 0.999045), (0.5, 0.959495), (1.0, 0.423190), (2.0, 5.2226e-4)],
)
def test_reception_is_the_nakagami_m3_closed_form(x: float, p_rx: float) -> None:
    assert reception(100.0 * x, 100.0) == pytest.approx(p_rx, abs=1e-6)


@settings(max_examples=15, deadline=None)
@example(distance=0.25, reach=346.0, seed=0)  # P_rx rounded to 1 + 2.2e-16 before min(1, .)
@given(distance=st.floats(0.0, 400.0), reach=st.floats(20.0, 500.0), seed=st.integers(0, 99))
def test_distance_loss_rate_follows_the_distance(distance: float, reach: float, seed: int) -> None:
    # n draws at one distance: the lost fraction is within 5 standard errors
    # sqrt(p(1-p)/n) (+1/n for p near 0 or 1) of 1 - P_rx(d).
    comms = CommsSection.model_validate({"loss_model": "distance", "loss_params": {"range": reach}})
    link = LinkChannel(LinkParams.of(comms, None), seed=seed, link=2)
    n = 4000
    lost = np.mean([link.lost(k, distance) for k in range(n)])
    p = 1.0 - reception(distance, reach)
    assert 0.0 <= p <= 1.0
    assert abs(lost - p) <= 5 * np.sqrt(p * (1 - p) / n) + 1.0 / n
    # The sign of the distance does not matter (a follower ahead of its sender: BD).
    assert _fates(comms, seed, -distance) == _fates(comms, seed, distance)


def _fates(comms: CommsSection, seed: int, distance: float) -> list[bool]:
    link = LinkChannel(LinkParams.of(comms, None), seed=seed, link=2)
    return [link.lost(k, distance) for k in range(200)]


def test_every_builtin_packs_into_its_row() -> None:
    cases = {
        "bernoulli": ({"loss": 0.25}, [0.25]),
        "gilbert-elliott": (
            {"gilbert_elliott": {"p_gb": 0.1, "p_bg": 0.4, "loss_good": 0.01}},
            [0.1, 0.4, 0.01, 1.0],
        ),
        "distance": ({"loss_params": {"range": 150.0}}, [150.0]),
    }
    for code, (name, (table, params)) in enumerate(cases.items()):
        row = link_row(CommsSection.model_validate({"loss_model": name, **table}), None, 0.01)
        assert row[COL["loss_model"]] == code
        l0 = COL["loss0"]
        np.testing.assert_array_equal(row[l0 : l0 + len(params)], params)
        assert not row[l0 + len(params) : l0 + models.LOSS_WIDTH].any()


@pytest.mark.slow
def test_distance_loss_in_the_simulator() -> None:
    # A range of 1e4 m loses nothing over the platoon's few metres (1 - P_rx = 4.5 x^6 + ...
    # ~ 1e-17 at x ~ 1e-3, 0 in float64): the run equals the lossless one to the last bit.
    # A range of 1.5 m (the paper's robots start 0.6 m apart: 5 % loss from the predecessor,
    # 30 % from the one before) loses packets, reproducibly for a seed.
    base = make(
        {
            "comms.rate": 10.0,
            "comms.timeout": 0.25,
            "sim.duration": 20.0,
            "sim.stop_on_collision": False,
        }
    )
    far = base.replace({"comms.loss_model": "distance", "comms.loss_params": {"range": 1e4}})
    np.testing.assert_array_equal(simulate(far).p, simulate(base).p)
    near = base.replace({"comms.loss_model": "distance", "comms.loss_params": {"range": 1.5}})
    a, b = simulate(near), simulate(near)
    np.testing.assert_array_equal(a.p, b.p)
    assert not np.array_equal(a.p, simulate(base).p)
    assert a.fallback, "a 1.5 m range must lose enough 10 Hz beacons to time out"


def test_unknown_loss_model_is_a_config_error() -> None:
    with pytest.raises((ConfigError, ValueError), match="unknown model 'shadowing'"):
        CommsSection.model_validate({"loss_model": "shadowing"})
