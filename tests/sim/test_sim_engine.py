"""The engine end to end: string (in)stability, batches, fallback, collisions, two-rate."""

from __future__ import annotations

import numpy as np
import pytest
from simcases import make, paper_data

from platoonlab.config import parse
from platoonlab.errors import SimulationError
from platoonlab.sim import from_batch, run_batch, simulate
from platoonlab.sim.kernel import CACC, FALLBACK, LEADER, STOPPED

DIP = [{"kind": "half-sine", "start": 5.0, "amplitude": -0.25, "omega": 1.0}]


def ten(updates: dict[str, object]) -> dict[str, object]:
    return {
        "platoon.vehicles": 10,
        "sim.duration": 80.0,
        "sim.initial": {"speeds": [5.0] * 10},
        **updates,
    }


def test_string_stable_design_shows_no_growth_along_ten_vehicles() -> None:
    # The paper's design (table two_pf_parameters): r = 2, h = 0.78 > h_min = 0.719
    # (eq. hmin_criteria), ||H_l||∞ <= 1/r (fig. two_pf_sim_string_stability).
    res = simulate(make(ten({}), segments=DIP))
    peak_a = np.abs(res.a).max(axis=0)
    assert np.all(np.diff(peak_a) <= 1e-12)  # acceleration peaks never grow
    emax = np.array([m["max_abs_spacing_error"] for m in res.vehicle_metrics[1:]])
    assert emax[2:].max() <= emax[1]  # vehicles 3..9 stay below vehicle 2
    assert not res.collisions


def test_string_unstable_design_grows_along_ten_vehicles() -> None:
    # Predecessor following (r = 1) with h = 0.3 s, far below its h_min = 2(τ+Δ)/(2 k_a + 1)
    # = 1.04 s (eq. hmin_criteria): the disturbance grows vehicle after vehicle.
    res = simulate(
        make(
            ten({"platoon.topology": "pf", "platoon.predecessors": None, "spacing.headway": 0.3}),
            segments=DIP,
        )
    )
    emax = np.array([m["max_abs_spacing_error"] for m in res.vehicle_metrics[1:]])
    assert np.all(np.diff(emax) > 0)
    assert emax[-1] > 1.5 * emax[0]
    assert all(x is not None and x > 1.0 for x in res.amplification()["linf"])


def test_batch_of_one_equals_single_run_to_the_last_bit() -> None:
    cfg = make({"comms.loss": 0.2, "comms.rate": 20.0, "sensors.speed_noise": 0.01})
    single = simulate(cfg)
    other = cfg.replace({"controller.kp": 0.2, "comms.seed": 5})
    batch = run_batch([other, cfg, other], keep=True)
    again = from_batch(cfg, batch, 1)
    for name in ("p", "v", "a", "u", "mode", "spacing_error"):
        np.testing.assert_array_equal(getattr(again, name), getattr(single, name))
    assert again.vehicle_metrics == single.vehicle_metrics
    lean = run_batch([cfg], keep=False)
    np.testing.assert_array_equal(lean.metrics[0], batch.metrics[1])
    assert lean.p is None


def test_batch_runs_differ_where_their_parameters_do() -> None:
    cfgs = [make({"controller.kp": kp}) for kp in (0.1, 0.2)]
    batch = run_batch(cfgs)
    assert not np.array_equal(batch.metrics[0], batch.metrics[1])
    with pytest.raises(SimulationError, match="structure"):
        run_batch([make(), make({"platoon.vehicles": 5})])


def test_fallback_starts_after_timeout_and_ends_when_data_returns() -> None:
    # Beacons at 1 Hz, no delay, timeout 0.5 s: data sent at t = m is older than 0.5 s from
    # t = m + 0.51 (first step with age > timeout) until the next beacon arrives at m + 1.
    res = simulate(
        make(
            {
                "comms.rate": 1.0,
                "comms.delay": 0.0,
                "comms.timeout": 0.5,
                "sim.duration": 10.0,
                "sim.initial": {"speeds": [3.0] * 4},
            }
        )
    )
    for i in (1, 2, 3):
        eps = [e for e in res.fallback if e["vehicle"] == i]
        assert len(eps) == 10
        for m, ep in enumerate(eps):
            assert ep["start"] == pytest.approx(m + 0.51)
            assert ep["end"] == pytest.approx(m + 1.0)
    assert set(np.unique(res.mode[:, 1:])) == {CACC, FALLBACK}
    assert np.all(res.mode[:, 0] == LEADER)


def test_fallback_never_triggers_with_fresh_data() -> None:
    res = simulate(make({"comms.timeout": 0.2}))
    assert res.fallback == []


def test_crafted_collision_is_reported_and_stops_the_run() -> None:
    # The leader brakes at -3 m/s^2 from 10 m/s; followers 2 m apart with the paper's
    # soft gains cannot stop in time.
    upd = {
        "sim.initial": {"speeds": [10.0] * 4, "positions": [0.0, -2.0, -4.0, -6.0]},
        "sim.duration": 20.0,
    }
    seg = [{"kind": "brake-to-stop", "start": 1.0, "value": -3.0}]
    res = simulate(make(upd, segments=seg))
    assert res.stopped_early
    first = res.collisions[0]
    assert first["vehicle"] == 1
    assert first["predecessor"] == 0
    assert first["gap"] <= 0
    assert res.t[-1] == pytest.approx(first["t"])
    assert res.summary()["collisions"][0] == first
    goes_on = simulate(make({**upd, "sim.stop_on_collision": False}, segments=seg))
    assert not goes_on.stopped_early
    assert goes_on.t[-1] == pytest.approx(20.0)
    assert len(goes_on.collisions) >= 1


def test_leader_brakes_to_stop_and_stays_at_rest() -> None:
    res = simulate(make({"sim.stop_on_collision": False}))
    v0 = res.v[:, 0]
    stop = np.argmax((res.t > 40.0) & (v0 == 0.0))
    assert stop > 0
    assert np.all(v0[stop:] == 0.0)
    assert np.all(res.u[stop:, 0] == 0.0)
    assert np.all(res.v >= 0.0)
    assert np.all(res.mode[-1, 1:] == STOPPED) or res.v[-1, 1:].min() >= 0.0


def test_two_rate_control_holds_commands_at_their_rates() -> None:
    res = simulate(
        make({"controller.rate": 10.0, "lowlevel.rate": 50.0, "lowlevel.jerk_limit": 2.0})
    )
    u = res.u[:, 1]
    # The low-level output changes only at its ticks (every 2 steps) ...
    changes = np.nonzero(np.diff(u) != 0.0)[0] + 1
    assert changes.size > 0
    assert np.all(changes % 2 == 0)
    # ... by at most jerk_limit / lowlevel.rate.
    assert np.abs(np.diff(u)).max() <= 2.0 / 50.0 + 1e-12
    # Without a jerk limit it follows the high-level command, which changes every 10 steps.
    held = simulate(make({"controller.rate": 10.0, "lowlevel.rate": 50.0})).u[:, 1]
    changes = np.nonzero(np.diff(held) != 0.0)[0] + 1
    assert np.all(changes % 10 == 0)


def test_sensor_bias_shifts_the_acc_equilibrium() -> None:
    # ACC at constant speed settles where kp (gap_measured - h v - d) = 0, i.e. the true
    # gap is h v + d - gap_bias.
    data = paper_data()
    data["controller"] = {"kind": "acc", "kp": 0.2, "kv": 0.7}
    data["platoon"] = {"vehicles": 4, "topology": "pf"}
    data["leader"] = {"segments": []}
    data["sensors"] = {"gap_bias": 0.25}
    data["sim"].update(duration=120.0, initial={"speeds": [5.0] * 4})
    res = simulate(parse(data))
    np.testing.assert_allclose(res.spacing_error[-1, 1:], -0.25, atol=1e-6)


def test_sensor_noise_is_seeded() -> None:
    upd = {"sensors.speed_noise": 0.05, "sensors.accel_noise": 0.02, "sensors.gap_noise": 0.1}
    a, b = simulate(make(upd)), simulate(make(upd))
    np.testing.assert_array_equal(a.p, b.p)
    c = simulate(make({**upd, "comms.seed": 1}))
    assert not np.array_equal(a.p, c.p)
    assert not np.array_equal(a.p, simulate(make()).p)


def test_public_api_and_memory_laws_through_fallback() -> None:
    # Ploeg's law keeps a state (memory = 1); it must survive switches to the ACC fallback.
    import platoonlab

    data = paper_data()
    data["controller"] = {"kind": "ploeg", "kp": 0.2, "kd": 0.7}
    data["platoon"] = {"vehicles": 4, "topology": "pf"}
    data["comms"] = {"rate": 1.0, "delay": 0.0, "timeout": 0.5}
    res = platoonlab.simulate(parse(data))
    assert isinstance(res, platoonlab.SimulationResult)
    assert len(res.fallback) > 0
    assert not res.collisions
    assert np.all(np.isfinite(res.u))


def test_gilbert_elliott_loss_in_the_engine_is_seeded() -> None:
    upd = {
        "comms.rate": 10.0,
        "comms.timeout": 0.35,
        "comms.loss_model": "gilbert-elliott",
        "comms.gilbert_elliott": {"p_gb": 0.05, "p_bg": 0.3},
    }
    a, b = simulate(make(upd)), simulate(make(upd))
    assert a.fallback == b.fallback
    assert len(a.fallback) > 0
    np.testing.assert_array_equal(a.p, b.p)
    c = simulate(make({**upd, "comms.seed": 3}))
    assert a.fallback != c.fallback


def test_a_law_with_the_wrong_signature_is_one_clear_error() -> None:
    import dataclasses

    from numba import njit
    from simcases import Probe

    @njit
    def bad_law(i, nbrs, p, v, a, u, known, gap, gap_rate, headway, standstill, length,
                params, mem, dt):  # fmt: skip
        return (0.0, 1.0)  # not a float

    class Bad(Probe):
        law = bad_law

    with pytest.raises(SimulationError, match=r"controller\.kind: the law must return a float"):
        simulate(dataclasses.replace(make(), controller_cls=Bad))

    @njit
    def typo_law(i, nbrs, p, v, a, u, known, gap, gap_rate, headway, standstill, length,
                 params, mem, dt):  # fmt: skip
        return p.nonexistent

    class Typo(Probe):
        law = typo_law

    with pytest.raises(SimulationError, match=r"does not compile .*nonexistent"):
        simulate(dataclasses.replace(make(), controller_cls=Typo))
