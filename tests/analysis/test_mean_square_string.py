"""The largest loss with mean-square string stability (platoonlab.analysis.mean_square_string).

Sources: the mean-square gains of platoonlab.analysis.mean_square_gain (held to batch
Monte-Carlo of the simulator by tests/analysis/test_mean_square_gain.py); the margin is
checked on both sides of itself against those gains.
"""

from __future__ import annotations

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis import mean_square_gain as msg
from platoonlab.analysis.mean_square import LOSS_TOL, jump_system, loss_margin
from platoonlab.analysis.mean_square_string import string_loss_margin
from platoonlab.analysis.sampled_model import spec_of

# PF, 1 Hz beacons, h = 3 s: E3/E2 is 1 - 1.3e-5 without loss (its sup at ω -> 0) and
# 1 + 1.2e-3 at q = 0.3, so follower 3's margin lies inside (0, 0.3); E2/E1 is 1.036 at
# q = 0 already (follower 2's margin is 0).
CASE = {"spacing.headway": 3.0, "comms.rate": 1.0}


def spacing_gains(spec: object, q: float) -> np.ndarray:
    fj = msg.forced_jump(spec)  # type: ignore[arg-type]
    return msg.gain_peaks(msg.adjoint(fj, np.full(len(fj.spec.links), q))).spacing.norm


@pytest.mark.slow
def test_the_string_margin_separates_holding_from_failing_gains() -> None:
    spec = spec_of(platform(CASE, topology="pf"))
    js = jump_system(spec)
    res = string_loss_margin(spec, js, loss_margin(js))
    assert res is not None
    per = dict(res.per_vehicle)
    assert per[2] == 0.0
    assert 0.0 < per[3] < 0.3
    assert res.overall == 0.0
    below = spacing_gains(spec, max(per[3] - 2 * LOSS_TOL, 0.0))
    above = spacing_gains(spec, per[3] + 2 * LOSS_TOL)
    assert below[1] <= 1.0 + 1e-9 < above[1]
    assert below[0] > 1.0


def test_two_vehicles_have_no_string_margin() -> None:
    spec = spec_of(platform({"platoon.vehicles": 2, "platoon.predecessors": 1,
                             "sim.initial": {"speeds": [10.0, 10.0]}}))  # fmt: skip
    js = jump_system(spec)
    assert string_loss_margin(spec, js, 1.0) is None
