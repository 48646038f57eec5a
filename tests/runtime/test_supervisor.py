"""The mode supervisor: the paper's law in closed form, ACC fallback, safe stop, modes."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from platoonlab.config import Config, load_config
from platoonlab.control.params import LinearGains
from platoonlab.modes import VehicleMode
from platoonlab.runtime.fusion import Estimate
from platoonlab.runtime.supervisor import Beacon, Supervisor

# Paper, table two_pf_parameters (examples/paper_tpf.toml): MPF r = 2, zero lengths.
KP, KV, KA, H, D = 0.1, 0.61, 0.41, 0.78, 0.6


@pytest.fixture
def config(paper_path: Path) -> Config:
    # the laws' own commands: the safety supervisor, on by default in the runtime, is
    # tested in tests/step/test_safety.py (it would act on OWN's 0.9 m gap)
    return load_config(paper_path).replace({"safety.enabled": False})


def _est(p: float, v: float, a: float, gap: float = 0.9, gap_rate: float = 0.1) -> Estimate:
    return Estimate(10.0, p, v, a, gap, gap_rate)


OWN = _est(-1.5, 1.0, 0.0)
B1 = Beacon(9.95, -0.6, 1.2, 0.1, 0.0)
B0 = Beacon(9.95, 0.0, 1.1, 0.2, 0.0)


def _paper_u(own: Estimate, b1: Beacon, b0: Beacon, kp: float = KP) -> float:
    # eq. control_input_with_uniform_delay for vehicle 2 with predecessors 1 and 0
    # (DESIGN.md sign): desired p_2 - p_1 = -(h v_2 + d), p_2 - p_0 = -(h v_1 + d + h v_2 + d).
    e1 = kp * (own.p - b1.p + H * own.v + D) + KV * (own.v - b1.v) + KA * (own.a - b1.a)
    e0 = kp * (own.p - b0.p + H * b1.v + D + H * own.v + D) + KV * (own.v - b0.v)
    e0 += KA * (own.a - b0.a)
    return -(e1 + e0)


def test_cacc_is_the_papers_law(config: Config) -> None:
    node = Supervisor(config, 2)
    d = node.decide(10.0, OWN, OWN, 0.0, {1: B1, 0: B0}, running=True, dt=0.1)
    assert d.mode == VehicleMode.CACC
    assert d.u == pytest.approx(_paper_u(OWN, B1, B0), abs=1e-12)
    assert d.stale == ()
    assert list(d.known) == [True, True, True, False]


def test_new_gains_apply_from_the_next_tick(config: Config) -> None:
    node = Supervisor(config, 2)
    node.set_gains(LinearGains(kp=0.2, kv=KV, ka=KA))
    d = node.decide(10.0, OWN, OWN, 0.0, {1: B1, 0: B0}, running=True)
    assert d.u == pytest.approx(_paper_u(OWN, B1, B0, kp=0.2), abs=1e-12)


def test_stale_neighbour_falls_back_to_acc_on_the_radar(config: Config) -> None:
    node = Supervisor(config, 2)
    old = Beacon(9.0, -0.6, 1.2, 0.1, 0.0)  # 1 s old > 5 beacons at 10 Hz
    d = node.decide(10.0, OWN, OWN, 0.0, {1: old, 0: B0}, running=True)
    assert (d.mode, d.stale) == (VehicleMode.ACC, (1,))
    # AccGains defaults (kp 0.2, kv 0.7, h = spacing.headway): Rajamani 2012, §5.3.
    assert d.u == pytest.approx(0.2 * (0.9 - H * 1.0 - D) + 0.7 * 0.1, abs=1e-12)


def test_stale_neighbour_and_no_range_brakes_to_a_stop(config: Config) -> None:
    node = Supervisor(config, 2)
    blind = _est(-1.5, 1.0, 0.0, gap=math.nan, gap_rate=math.nan)
    d = node.decide(10.0, blind, blind, 0.0, {0: B0}, running=True)
    assert (d.mode, d.u, d.stale) == (VehicleMode.STOP, 0.0, (1,))


def test_mode_precedence(config: Config) -> None:
    node = Supervisor(config, 2)
    nb = {1: B1, 0: B0}
    assert node.decide(10.0, OWN, OWN, 0.0, nb, running=False).mode == VehicleMode.IDLE
    got = node.decide(10.0, OWN, OWN, 0.0, nb, running=True, stopping=True)
    assert got.mode == VehicleMode.STOP
    got = node.decide(10.0, OWN, OWN, 0.0, nb, running=False, stopping=True, estop=True)
    assert got.mode == VehicleMode.ESTOP


def test_leader_follows_the_papers_profile(config: Config) -> None:
    node = Supervisor(config, 0)
    rest = _est(0.0, 1.0, 0.0, math.nan, math.nan)

    def u(t: float, est: Estimate = rest) -> float:
        d = node.decide(t, est, est, 0.0, {}, running=True)
        assert d.mode == VehicleMode.LEADER
        return d.u

    # Step 0.1 from 5 s; half-sine -0.25 sin(t - 15) on [15, 15 + π]; brake -0.2 from 40 s.
    assert u(4.0) == 0.0
    assert u(6.0) == pytest.approx(0.1)
    assert u(15.0 + math.pi / 2) == pytest.approx(0.1 - 0.25, abs=1e-4)
    assert u(41.0) == pytest.approx(-0.2)
    stopped = _est(50.0, 0.0, 0.0, math.nan, math.nan)
    assert u(45.0, stopped) == 0.0
    assert u(46.0) == 0.0  # at rest for good, whatever the speed estimate says


def test_predict_extrapolates_neighbours_to_t_minus_delay(config: Config) -> None:
    node = Supervisor(config.replace({"comms.stale": "predict"}), 2)
    plain = Supervisor(config, 2)
    t = 10.2  # beacons from 9.95, Δ = 0.05: extrapolate by h = 0.2 s
    h = t - 0.05 - 9.95

    def ahead(b: Beacon) -> Beacon:
        return Beacon(b.t, b.p + b.v * h + 0.5 * b.a * h * h, b.v + b.a * h, b.a, b.u)

    got = node.decide(t, OWN, OWN, 0.0, {1: B1, 0: B0}, running=True).u
    want = plain.decide(t, OWN, OWN, 0.0, {1: ahead(B1), 0: ahead(B0)}, running=True).u
    assert got == pytest.approx(want, abs=1e-12)


def test_a_follower_held_at_rest_is_stopped_and_moves_off_in_cacc(config: Config) -> None:
    node = Supervisor(config, 1)
    rest = _est(-0.6, 0.0, 0.0, gap=0.6, gap_rate=0.0)  # desired gap h 0 + d: u = 0
    still = Beacon(9.95, 0.0, 0.0, 0.0, 0.0)
    d = node.decide(10.0, rest, rest, 0.0, {0: still}, running=True)
    assert (d.mode, d.u) == (VehicleMode.STOPPED, 0.0)
    moving = Beacon(9.95, 0.0, 0.5, 0.1, 0.0)  # the leader moves off: the law asks u > 0
    d = node.decide(10.0, rest, rest, 0.0, {0: moving}, running=True)
    assert d.mode == VehicleMode.CACC
    assert d.u > 0.0


def test_a_neighbour_never_heard_from_is_unknown_and_zero_in_the_view(config: Config) -> None:
    node = Supervisor(config.replace({"comms.stale": "predict"}), 2)
    d = node.decide(10.0, OWN, OWN, 0.0, {1: B1}, running=True)
    assert (d.mode, d.stale) == (VehicleMode.ACC, (0,))
    assert list(d.known) == [False, True, True, False]
    assert (node.vp[0], node.vv[0], node.va[0], node.vu[0]) == (0.0, 0.0, 0.0, 0.0)
    assert math.isfinite(d.u)
