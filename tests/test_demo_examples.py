"""The demo's two simulations say what the README and their comments say.

examples/paper_experiment.toml: the paper's leader command (A_0 = 0.05 m/s^2 from 5 s, the
half-sine -A_d, A_d = 0.25 m/s^2, from 15 s, braking at -A_0 from 40 s) stops the platoon
without collision. examples/collision_brake.toml: under a long -0.2 m/s^2 brake, vehicle 1
(r_1 = 1) tends to the spacing error e = a_0 (1 - kv h) / kp = -1.05 m and touches the
leader once h v + d + e <= 0, i.e. below v = (-e - d) / h = 0.58 m/s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoonlab import load_config
from platoonlab.sim import simulate

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
KP, KV, H, D = 0.1, 0.61, 0.78, 0.6  # table two_pf_parameters


def test_paper_experiment_follows_the_paper_and_stops_without_collision() -> None:
    res = simulate(load_config(EXAMPLES / "paper_experiment.toml"))
    u0 = res.leader_command
    assert np.allclose(u0[(res.t >= 5.0) & (res.t < 15.0)], 0.05)  # A_0
    assert u0[(res.t >= 15.0) & (res.t < 15.0 + np.pi)].min() == pytest.approx(-0.2, abs=1e-3)
    braking = (res.t >= 40.0) & (res.t < 60.0)
    assert np.allclose(res.u[braking, 0], -0.05)  # -A_0
    assert res.collisions == []
    assert np.all(res.v[-1] < 0.05)  # the platoon has come to rest
    # a gentle brake: |a_0| < d kp / (1 - kv h) = 0.114, so every gap stays open
    assert D * KP / (1 - KV * H) > 0.05
    assert np.nanmin(res.gap[:, 1:]) > 0.3


def test_collision_brake_is_vehicle_1_at_the_closed_form_speed() -> None:
    res = simulate(load_config(EXAMPLES / "collision_brake.toml"))
    (hit,) = res.collisions
    assert (hit["vehicle"], hit["predecessor"]) == (1, 0)
    assert hit["t"] > 40.0  # during the brake
    e_limit = -0.2 * (1 - KV * H) / KP
    assert e_limit == pytest.approx(-1.0484, abs=1e-4)
    k = int(np.searchsorted(res.t, hit["t"]))
    v_contact = (-e_limit - D) / H  # 0.58 m/s
    assert res.v[k, 1] < v_contact
    assert res.spacing_error[k, 1] < -0.9  # on its way to -1.05 m
    assert np.nanmin(res.gap[:, 2:]) > 0.0  # vehicles 2 and 3 (r_i = 2) keep their gaps
