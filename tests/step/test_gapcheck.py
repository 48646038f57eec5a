"""The redundant gap check (platoonlab.step.gapcheck) and the injected faults
(platoonlab.step.faults): every fault kind is detected within the bound the module states
and condemns the right source, no false alarm without faults, and without the check the
faults do harm (so these tests can fail)."""

from __future__ import annotations

import math
import sys
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from platoonlab.config import Config
from platoonlab.errors import ConfigError
from platoonlab.sim import simulate
from platoonlab.sim.engine import run_batch
from platoonlab.step import faults, gapcheck

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "sim"))
from simcases import make

EXPERIMENT = tomllib.loads(
    (Path(__file__).resolve().parents[2] / "examples" / "paper_experiment.toml").read_text()
)
"""The paper's experiment (its gentle brake: the table's gains collide at -0.2 m/s^2)."""
NOISE = {"sensors.gap_noise": 0.05, "sensors.speed_noise": 0.02, "sensors.accel_noise": 0.02}
"""The paper's scenario with noise: its LIDAR's 5 cm, odometry 2 cm/s, IMU 2 cm/s^2."""
SOURCE = {"stuck": "radar", "dropout": "radar", "bias": "radar", "noise": "radar", "spoof": "v2v"}
DT = 0.01


def noisy(extra: dict[str, Any] | None = None) -> Config:
    """The paper's experiment with noise and the check on, and ``extra`` changes."""
    base = NOISE | {"gap_check.enabled": True, "sim.duration": 75.0}
    return make(base | (extra or {}), segments=EXPERIMENT["leader"]["segments"])


def fault(
    kind: str, vehicle: int, start: float, size: float = 0.0, duration: float = 20.0
) -> dict[str, Any]:
    return {"kind": kind, "vehicle": vehicle, "start": start, "duration": duration, "size": size}


def drive(cfg: Config, rows: list[tuple[float, ...]], steps: int, seed: int) -> np.ndarray:
    """The stage of follower 1 on a synthetic gap g(t) = 8 + 2 sin(0.4 t) [m]: the radar
    with the config's noise through the injected faults ``rows``, source B with the
    broadcast's noise (age 0.05 s). Returns the state."""
    rng = np.random.default_rng(seed)
    gp = gapcheck.vehicle_rows(cfg)
    gs = gapcheck.fresh_state(cfg.n)
    fl = np.array(rows, dtype=np.float64).reshape(-1, 5)
    s = cfg.sensors
    age = 0.05
    for k in range(steps):
        t = k * DT
        g = 8.0 + 2.0 * math.sin(0.4 * t)
        c = 0.8 * math.cos(0.4 * t)
        a = faults.radar(
            fl,
            1,
            t,
            DT,
            g + s.gap_noise * rng.standard_normal(),
            gs,
            gapcheck.HELD,
            np.uint64(seed),
            k,
        )
        b = g + faults.v2v_offset(fl, 1, t, DT) + s.speed_noise * age * rng.standard_normal()
        gapcheck.check(1, gp, gs, t, DT, a, b, age, c)
    return gs


def delay_of(gs: np.ndarray, source: str) -> float:
    col = gapcheck.RADAR_T if source == "radar" else gapcheck.V2V_T
    return float(gs[1, col])


KIND_SIZE = st.sampled_from(["stuck", "dropout", "bias", "noise", "spoof"]).flatmap(
    lambda k: st.tuples(
        st.just(k),
        st.just(0.0)
        if k in ("stuck", "dropout")
        else st.floats(0.3, 1.5)
        if k == "noise"
        else st.floats(0.5, 3.0).map(lambda x: x) | st.floats(-3.0, -0.5),
    )
)


@settings(max_examples=40, deadline=None)
@given(ks=KIND_SIZE, onset=st.floats(1.0, 8.0), seed=st.integers(0, 2**31))
def test_the_stage_detects_every_kind_within_its_bound(
    ks: tuple[str, float], onset: float, seed: int
) -> None:
    kind, size = ks
    cfg = noisy()
    code = faults.KINDS[kind].code
    gs = drive(cfg, [(code, 1, onset, onset + 5.0, size)], int((onset + 3.0) / DT), seed)
    bound = gapcheck.detection_bound(cfg, kind, size, 0.05, DT)
    assert bound < 1.0, bound
    detected = delay_of(gs, SOURCE[kind])
    assert detected - onset <= bound + 1e-9, (kind, size, detected - onset, bound)
    assert detected >= onset - 1e-9
    other = "v2v" if SOURCE[kind] == "radar" else "radar"
    assert math.isnan(delay_of(gs, other)), "the healthy source was condemned"
    assert math.isnan(gs[1, gapcheck.STOP_T]), "a safe stop although one source is healthy"


def test_the_stage_has_no_false_alarm_over_an_hour_at_100_hz() -> None:
    gs = drive(noisy(), [(0, 0, 0, 0, 0)], 360_000, seed=5)
    assert np.isnan(gs[1, [gapcheck.RADAR_T, gapcheck.V2V_T, gapcheck.STOP_T]]).all()


def test_the_false_alarm_interval_is_siegmunds() -> None:
    """ARL0 = (e^{2 k b} - 2 k b - 1) / (2 k^2), b = H + 1.166 (Basseville and Nikiforov
    1993, eq. 5.2.44), halved for two sides: H = 20, k = 0.5 gives 1.557e9 ticks."""
    assert gapcheck.false_alarm_interval(noisy()) == pytest.approx(1.557e9, rel=1e-3)


def test_a_lost_source_and_a_condemned_one_make_a_safe_stop() -> None:
    cfg = noisy()
    gp, gs = gapcheck.vehicle_rows(cfg), gapcheck.fresh_state(cfg.n)
    assert gapcheck.check(1, gp, gs, 0.0, DT, 5.0, 5.0, 0.05, 0.0) == 5.0
    # the radar drops out: B is used (DEGRADED)
    assert gapcheck.check(1, gp, gs, DT, DT, math.nan, 5.01, 0.05, 0.0) == 5.01
    assert gs[1, gapcheck.RADAR_WHY] == gapcheck.T_DROPOUT
    # then V2V is too old: no source left, a safe stop, never a NaN gap passed as trusted
    assert math.isnan(gapcheck.check(1, gp, gs, 2 * DT, DT, 5.0, 5.0, 5.0, 0.0))
    assert gs[1, gapcheck.STOP_WHY] == gapcheck.T_NONE
    assert math.isnan(gapcheck.check(1, gp, gs, 3 * DT, DT, 5.0, 5.0, 0.05, 0.0))


# ------------------------------------------------------------ the paper's scenario
def _random_faults(n_runs: int, seed: int) -> list[tuple[str, int, float, float]]:
    rng = np.random.default_rng(seed)
    out = []
    for m in range(n_runs):
        kind = faults.FAULT_KINDS[m % 5] if m < 10 else str(rng.choice(faults.FAULT_KINDS))
        size = {
            "bias": rng.uniform(0.5, 2.0) * rng.choice([-1, 1]),
            "noise": rng.uniform(0.3, 1.0),
            "spoof": rng.uniform(0.5, 3.0) * rng.choice([-1, 1]),
        }.get(kind, 0.0)
        out.append((kind, int(rng.integers(1, 4)), float(rng.uniform(8.0, 60.0)), float(size)))
    return out


@pytest.mark.slow
def test_every_fault_kind_in_the_papers_scenario_is_detected_within_its_bound() -> None:
    cases = _random_faults(15, seed=18)
    configs = [noisy({"faults": [fault(k, i, t0, s)]}) for k, i, t0, s in cases]
    batch = run_batch(configs, seeds=list(range(len(cases))))
    assert batch.detections is not None
    for (kind, i, t0, size), cfg, det in zip(cases, configs, batch.detections, strict=True):
        events = gapcheck.detection_events(cfg, det)
        mine = [e for e in events if e["vehicle"] == i and e["kind"] == kind]
        assert mine, (kind, i, t0, size, events)
        first = mine[0]
        assert first["condemned"] == SOURCE[kind], (kind, size, events)
        bound = gapcheck.detection_bound(cfg, kind, size, cfg.delay, DT)
        assert first["delay"] <= bound + 1e-9, (kind, size, first, bound)
        assert not [e for e in events if e["kind"] is None], events  # no false alarm
        assert not [e for e in events if e["condemned"] == "safe stop"], events


@pytest.mark.slow
def test_no_false_alarm_in_long_fault_free_runs_of_the_papers_scenario() -> None:
    cfg = noisy({"sim.duration": 600.0})
    batch = run_batch([cfg] * 4, seeds=[1, 2, 3, 4])
    assert batch.detections is not None
    assert np.isnan(batch.detections[:, :, [0, 2, 4]]).all(), batch.detections


@pytest.mark.slow
def test_the_fault_free_run_with_the_check_is_the_run_without_it() -> None:
    on = simulate(noisy({"comms.seed": 3}))
    off = simulate(noisy({"comms.seed": 3, "gap_check.enabled": "auto"}))
    np.testing.assert_array_equal(on.p, off.p)
    assert on.detections == []
    assert off.detections is None


@pytest.mark.slow
def test_a_spoofed_position_is_detected_the_radar_kept_and_without_the_check_it_collides() -> None:
    spoof = {"faults": [fault("spoof", 2, 20.0, 3.0, 40.0)]}
    with_check = simulate(noisy(spoof))
    without = simulate(noisy(spoof | {"gap_check.enabled": False}))
    assert without.collisions, "the spoof did no harm: the test could not fail"
    assert not with_check.collisions
    (e,) = [e for e in with_check.detections or [] if e["vehicle"] == 2]
    assert (e["condemned"], e["kind"]) == ("v2v", "spoof")
    assert e["delay"] <= gapcheck.detection_bound(noisy(spoof), "spoof", 3.0, 0.05, DT)


@pytest.mark.slow
def test_a_stuck_radar_collides_an_acc_follower_without_the_check_and_not_with_it() -> None:
    acc = {"controller": {"kind": "acc"}, "platoon.topology": "pf", "platoon.predecessors": None}
    stuck = acc | {"faults": [fault("stuck", 1, 38.0, duration=40.0)]}
    without = simulate(noisy(stuck | {"gap_check.enabled": False}))
    with_check = simulate(noisy(stuck))
    assert without.collisions, "the stuck radar did no harm: the test could not fail"
    assert not with_check.collisions
    assert [e["condemned"] for e in with_check.detections or []] == ["radar"]


def test_faults_are_validated_with_one_line_errors() -> None:
    with pytest.raises(ConfigError, match=r"faults\[0\]\.vehicle: must be a follower"):
        make({"faults": [fault("bias", 4, 1.0, 1.0)]})
    with pytest.raises(ConfigError, match="size"):
        make({"faults": [fault("stuck", 1, 1.0, 1.0)]})
    with pytest.raises(ConfigError, match="kind"):
        make({"faults": [fault("melt", 1, 1.0)]})
    with pytest.raises(ConfigError, match=r"gap_check\.threshold"):
        make({"gap_check.threshold": -1.0})


def test_events_are_matched_to_the_latest_fault_begun_and_false_alarms_named() -> None:
    cfg = noisy({"faults": [fault("bias", 1, 10.0, 1.0), fault("stuck", 1, 30.0)]})
    det = np.full((cfg.n, gapcheck.N_EVENTS), np.nan)
    det[1, 0:2] = (30.04, gapcheck.T_STUCK)  # the radar, by the stuck test
    det[2, 4:6] = (5.0, gapcheck.T_AMBIG)  # a safe stop on a fault-free vehicle
    events = gapcheck.detection_events(cfg, det)
    assert [(e["vehicle"], e["condemned"], e["test"], e["kind"]) for e in events] == [
        (2, "safe stop", "ambiguous", None),
        (1, "radar", "stuck", "stuck"),
    ]
    assert events[1]["delay"] == pytest.approx(0.04)
    assert gapcheck.event_line(events[0]).endswith("a false alarm (no fault injected)")
    assert "stuck fault from 30.00 s, delay 0.04 s" in gapcheck.event_line(events[1])
