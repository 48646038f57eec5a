"""A bag recorded by ``platoonlab launch`` compares against its own config with small errors.

The paper's platoon (examples/paper_tpf.toml, table two_pf_parameters) as real processes
(runtime/launch.py Platform, Zenoh on loopback, sim adapters, 10 Hz controller and
beacons), time-scaled 2x for 28 s of platform time (the leader's step at 5 s and its dip
at 15 s), recorded into per-process MCAP segments. The simulator replays the recorded
leader with the same controller; the processes differ from it only by beacon phase and
loop jitter (tests/runtime/test_platform.py explains the 0.05 m gap RMS it allows), so
the spacing errors agree to 0.1 m RMS and the speeds to 0.05 m/s, and identification finds
the configured tau = 0.9 s.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoonlab.config import load_config
from platoonlab.experiment.align import align
from platoonlab.experiment.compare import compare
from platoonlab.experiment.identify import identify
from platoonlab.io.recording_reader import read_recording
from platoonlab.runtime.launch import Platform

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
SCALE = 2.0  # 4 overloaded 2 cores (4 vehicles with 200 Hz low-level loops)
DURATION = 28.0  # [s] platform time


@pytest.fixture(scope="module")
def launched(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    tmp = tmp_path_factory.mktemp("launch")
    text = PAPER.read_text(encoding="utf-8")
    text = text.replace('kind = "linear"', 'kind = "linear"\nrate = 10.0')
    text = text.replace("[comms]", "[comms]\nrate = 10.0")
    # The law's own run: the safety supervisor (on in launch by default) off in the launch
    # and in the replay alike. Its interventions would also bias the lag identified from
    # u -> a (measured with it on: vehicle 2's tau 0.850 s for 0.9 s).
    text += f"\n[safety]\nenabled = false\n\n[runtime]\ntime_scale = {SCALE}\n"
    path = tmp / "platoon.toml"
    path.write_text(text, encoding="utf-8")
    bag = tmp / "bag"
    with Platform(path, bag=bag) as platform:
        platform.start()
        platform.wait(duration=DURATION)
        platform.stop()
    return path, bag


def test_launch_bag_compares_against_its_own_config(launched: tuple[Path, Path]) -> None:
    path, bag = launched
    config = load_config(path)
    rec = read_recording(bag, config.experiment, n=config.n)
    assert rec.n == 4
    result = compare(config, align(rec, config.experiment), source=str(bag))
    print(result)  # the measured figures, for the log
    assert result.experiment.t[-1] > 0.8 * DURATION
    assert result.leader_source == "its recorded command"
    for vc in result.vehicles:
        assert vc.rmse["speed"] < 0.05
        if vc.vehicle > 0:
            assert vc.rmse["spacing_error"] < 0.1


def test_launch_bag_identifies_the_configured_lag(launched: tuple[Path, Path]) -> None:
    path, bag = launched
    config = load_config(path)
    rec = read_recording(bag, config.experiment, n=config.n)
    ident = identify(rec, align(rec, config.experiment))
    np.testing.assert_allclose([e.tau for e in ident.taus], 0.9, rtol=0.05)
    assert {(ln.sender, ln.receiver) for ln in ident.links} == set(config.topology.links())
    for ln in ident.links:
        assert ln.loss < 0.05  # loopback, no netem
        assert ln.received > 0.8 * DURATION * 10.0  # 10 Hz beacons
