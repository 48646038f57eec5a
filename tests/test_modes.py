"""One set of vehicle modes: the enum, the .msg constants, the kernels, the simulator's
results and the runtime's supervisor name the same situation the same way."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.config import load_config
from platoonlab.gcs.snapshot import MODES
from platoonlab.io import msgs
from platoonlab.modes import VehicleMode, mode_label, mode_name
from platoonlab.runtime.fusion import Estimate
from platoonlab.runtime.supervisor import Beacon, Supervisor
from platoonlab.sim import MODE_NAMES
from platoonlab.sim import kernel as k

SRC = Path(platoonlab.__file__).parent


def test_msg_constants_are_the_enum_name_by_name_and_value_by_value() -> None:
    want = {f"MODE_{m.name}": int(m) for m in VehicleMode}
    assert msgs.constants("VehicleState", "MODE_") == want


def test_kernel_constants_are_the_enums_values() -> None:
    codes = (k.LEADER, k.CACC, k.FALLBACK, k.STOPPED)
    assert codes == (VehicleMode.LEADER, VehicleMode.CACC, VehicleMode.ACC, VehicleMode.STOPPED)
    assert all(type(c) is int for c in codes)  # plain ints: Numba folds them in


def test_names_of_results_page_and_events_come_from_the_enum() -> None:
    assert {int(m): m.name.lower() for m in VehicleMode} == MODE_NAMES
    assert tuple(m.name for m in VehicleMode) == MODES
    assert (mode_name(7), mode_label(3), mode_name(99)) == ("STOPPED", "acc", "UNKNOWN(99)")


def _mode_literals(path: Path) -> list[str]:
    """``mode=<int>`` keywords and ``mode = <int>`` assignments (a code written as a number)."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        pairs: list[tuple[str, ast.AST]] = []
        if isinstance(node, ast.Call):
            pairs = [(kw.arg or "", kw.value) for kw in node.keywords]
        elif isinstance(node, ast.Assign):
            pairs = [(t.id, node.value) for t in node.targets if isinstance(t, ast.Name)]
        for name, value in pairs:
            if name == "mode" and isinstance(value, ast.Constant) and type(value.value) is int:
                found.append(f"{path.relative_to(SRC)}:{node.lineno}")
    return found


def test_no_mode_code_is_written_as_a_number_in_the_package() -> None:
    found = [hit for path in sorted(SRC.rglob("*.py")) for hit in _mode_literals(path)]
    assert found == []


def _decide(node: Supervisor, res: platoonlab.SimulationResult, s: int) -> VehicleMode:
    """The runtime supervisor's mode for vehicle ``node.i`` in the simulated state at sample
    ``s``: own estimate and range sensor from the trajectory, every neighbour's beacon fresh."""
    i, t = node.i, float(res.t[s])
    gap = float(res.gap[s, i]) if i > 0 else math.nan
    rate = float(res.v[s, i - 1] - res.v[s, i]) if i > 0 else math.nan
    est = Estimate(t, float(res.p[s, i]), float(res.v[s, i]), float(res.a[s, i]), gap, rate)
    beacons = {
        int(j): Beacon(t, float(res.p[s, j]), float(res.v[s, j]), float(res.a[s, j]), 0.0)
        for j in node.nbrs
    }
    u_own = float(res.u[s - 1, i]) if s > 0 else 0.0
    return node.decide(t, est, est, u_own, beacons, running=True, dt=0.1).mode


def test_simulated_and_runtime_runs_name_the_same_mode_for_the_same_situation(
    paper_path: Path,
) -> None:
    config = load_config(paper_path)
    res = platoonlab.simulate(config)
    # The paper's run: at rest until the leader's step at 5 s, then cruising.
    assert set(np.unique(res.mode[:, 0])) == {VehicleMode.LEADER}
    assert res.mode[0, 1] == VehicleMode.STOPPED  # followers held at rest
    assert res.mode[int(10.0 / config.sim.dt), 1:].tolist() == [VehicleMode.CACC] * 3
    nodes = [Supervisor(config, i) for i in range(config.n)]
    window = 20  # samples: skip the switches, where Δ and the speed threshold differ
    compared = dict.fromkeys(VehicleMode, 0)
    for s in range(window, res.t.size - window, 25):
        for node in nodes:
            sim = res.mode[s - window : s + window + 1, node.i]
            if np.any(sim != sim[0]):
                continue
            assert _decide(node, res, s) == VehicleMode(int(sim[0])), (res.t[s], node.i)
            compared[VehicleMode(int(sim[0]))] += 1
    assert compared[VehicleMode.LEADER] > 50
    assert compared[VehicleMode.CACC] > 100
    assert compared[VehicleMode.STOPPED] > 10


def test_stale_neighbours_are_acc_in_the_simulator_and_the_runtime(paper_path: Path) -> None:
    text = paper_path.read_text(encoding="utf-8").replace(
        "delay = 0.05          # s", "delay = 0.05\nloss = 0.9\ntimeout = 0.3"
    )
    config = platoonlab.loads(text)
    res = platoonlab.simulate(config)
    assert np.any(res.mode[:, 1:] == VehicleMode.ACC)
    assert res.fallback  # the episodes are read from the same code
    node = Supervisor(config, 2)
    est = Estimate(10.0, -1.5, 1.0, 0.0, 0.9, 0.1)
    old = Beacon(9.0, -0.6, 1.2, 0.1, 0.0)  # older than comms.timeout
    got = node.decide(10.0, est, est, 0.0, {1: old, 0: old}, running=True, dt=0.1)
    assert got.mode == VehicleMode.ACC


@pytest.mark.parametrize("mode", list(VehicleMode))
def test_every_mode_survives_a_bag_round_trip(mode: VehicleMode) -> None:
    beat = msgs.make(
        "Heartbeat", vehicle=1, seq=1, stamp_ns=0, t=0.0, mode=mode, started=True, recording=False
    )
    assert VehicleMode(msgs.decode(msgs.encode(beat), "Heartbeat").mode) is mode
