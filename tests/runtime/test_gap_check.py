"""The runtime vehicle's gap check (platoonlab.runtime.supervisor.Supervisor.check_gap) is
the simulator's stage: on a recorded input sequence it reaches the same verdict, at the
same time, as platoonlab.step.gapcheck driven directly; a spoofed position condemns V2V
and keeps the radar; no trusted source stops the vehicle; the simulated radar goes
through the injected faults."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from platoonlab.config import Config, load_config
from platoonlab.modes import VehicleMode
from platoonlab.runtime.fusion import Estimate
from platoonlab.runtime.supervisor import Beacon, Supervisor
from platoonlab.step import gapcheck

PERIOD = 0.1  # the platform's 10 Hz controller [s]


def _config(paper_path: Path, kind: str, size: float) -> Config:
    cfg = load_config(paper_path).replace(
        {"safety.enabled": False, "sensors.gap_noise": 0.05, "sensors.speed_noise": 0.02}
    )
    fault = {"kind": kind, "vehicle": 1, "start": 3.0, "duration": 5.0, "size": size}
    return cfg.replace({"faults": [fault]})


def _recording(
    seed: int, ticks: int, dropout_from: float = math.inf
) -> list[tuple[float, Estimate, Beacon, float]]:
    """(t, own estimate, the predecessor's newest beacon, raw range reading) per tick:
    the predecessor 8 m ahead at 1 m/s, beacons 0.05 s old, the radar's 5 cm noise."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(ticks):
        t = k * PERIOD
        own = Estimate(t, t, 1.0, 0.0, 8.0, 0.0)
        beacon = Beacon(t - 0.05, t - 0.05 + 8.0, 1.0 + 0.02 * rng.standard_normal(), 0.0, 0.0)
        raw = 8.0 + 0.05 * rng.standard_normal() if t < dropout_from else math.nan
        out.append((t, own, beacon, raw))
    return out


def _replay(cfg: Config, rec: list[tuple[float, Estimate, Beacon, float]]) -> np.ndarray:
    """The step stage on the same inputs, without the runtime."""
    gp, gs = gapcheck.vehicle_rows(cfg), gapcheck.fresh_state(cfg.n)
    rx, rx_ts = np.zeros((1, 4)), np.zeros(1)
    for k, (t, own, b, raw) in enumerate(rec):
        rx[0] = (b.p, b.v, b.a, b.u)
        rx_ts[0] = b.t
        spoof = cfg.faults[0].size if cfg.faults[0].kind == "spoof" and 3.0 <= t < 8.0 else 0.0
        gap, age = gapcheck.v2v_gap(rx, 0, t, rx_ts, spoof, own.p, 0.0)
        rate = b.v + b.a * age - own.v
        gapcheck.check(1, gp, gs, t, PERIOD if k else 0.0, raw, gap, age, rate)
    return gs


def _run(node: Supervisor, rec: list[tuple[float, Estimate, Beacon, float]]) -> list[object]:
    out = []
    for k, (t, own, b, raw) in enumerate(rec):
        out.append(
            node.decide(
                t, own, own, 0.0, {0: b}, running=True, dt=PERIOD if k else 0.0, raw_gap=raw
            )
        )
    return out


def test_the_vehicle_stage_gives_the_step_stages_verdict_on_a_recording(paper_path: Path) -> None:
    cfg = _config(paper_path, "spoof", 1.5)
    rec = _recording(3, 100)
    node = Supervisor(cfg, 1)
    decisions = _run(node, rec)
    ref = _replay(cfg, rec)
    events = slice(gapcheck.RADAR_T, gapcheck.RADAR_T + gapcheck.N_EVENTS)
    np.testing.assert_array_equal(node.gs[1, events], ref[1, events])
    assert ref[1, gapcheck.V2V_T] == 3.0  # the spoof's onset tick, the radar kept
    assert math.isnan(ref[1, gapcheck.RADAR_T])
    assert decisions[-1].condemned == ("v2v",)  # type: ignore[attr-defined]
    assert decisions[-1].mode == VehicleMode.CACC  # type: ignore[attr-defined]
    # the law's view has the radar's predecessor position, not the spoofed one
    assert abs(node.vp[0] - (rec[-1][1].p + rec[-1][3])) < 1e-12


def test_no_trusted_source_stops_the_vehicle(paper_path: Path) -> None:
    cfg = _config(paper_path, "spoof", 1.5)
    rec = _recording(4, 100, dropout_from=6.0)  # V2V condemned at 3 s, then the radar drops out
    decisions = _run(Supervisor(cfg, 1), rec)
    assert decisions[-1].condemned == ("radar", "v2v", "safe stop")  # type: ignore[attr-defined]
    assert decisions[-1].mode == VehicleMode.STOP  # type: ignore[attr-defined]
    np.testing.assert_array_equal(_replay(cfg, rec)[1, gapcheck.STOP_T], 6.0)


def test_without_faults_the_runtime_check_is_off(paper_path: Path) -> None:
    cfg = load_config(paper_path)
    node = Supervisor(cfg, 1)
    assert not node.gap_check
    assert (
        node.decide(
            1.0, *[Estimate(1.0, 0.0, 1.0, 0.0, 8.0, 0.0)] * 2, 0.0, {}, running=True
        ).condemned
        == ()
    )
