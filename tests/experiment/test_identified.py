"""The identified config: TOML that loads, values in the right fields, uncertainty as comments."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest
from synth_platoon import DELAY, DURATION, JITTER, TAUS

from platoonlab.cli import main
from platoonlab.config import Config, ExperimentSection, load_config, loads
from platoonlab.errors import InputError
from platoonlab.experiment.align import align
from platoonlab.experiment.identified import document, dumps, to_toml
from platoonlab.experiment.identify import identify
from platoonlab.io.recording_reader import read_recording
from platoonlab.io.recording_writer import write_bag

ESTIMATE = ExperimentSection(clock_offsets="estimate")


@pytest.fixture(scope="module")
def ident(noisy, tmp_path_factory: pytest.TempPathFactory):  # type: ignore[no-untyped-def]
    path = write_bag(noisy[0], tmp_path_factory.mktemp("ident") / "run", "mcap")
    rec = read_recording(path, ESTIMATE)
    return identify(rec, align(rec, ESTIMATE))


def test_without_a_base_the_papers_values_and_the_recorded_topology(ident) -> None:  # type: ignore[no-untyped-def]
    cfg = loads(to_toml(ident))
    # The recorded links 0->1, 0->2, 1->2, 1->3, 2->3 are the paper's MPF with r = 2.
    assert cfg.topology.neighbors == ((), (0,), (1, 0), (2, 1))
    assert cfg.gain("kp") == (0.1,) * 4  # table two_pf_parameters
    np.testing.assert_allclose([v.tau for v in cfg.vehicles], TAUS, rtol=0.05)
    assert cfg.delay == pytest.approx(DELAY + JITTER / 2, rel=0.05)
    assert cfg.comms.jitter is not None
    assert cfg.comms.jitter.dist == "normal"
    assert {(ln.sender, ln.receiver) for ln in cfg.comms.links} == set(cfg.topology.links())
    assert cfg.sensors.speed_noise == pytest.approx(0.01, rel=0.05)


def test_uncertainties_are_comments(ident) -> None:  # type: ignore[no-untyped-def]
    text = to_toml(ident)
    head = [ln for ln in text.splitlines() if ln.startswith("#")]
    assert any("vehicle 2: 1.1" in ln and "±" in ln for ln in head)
    assert any(ln.startswith("#   0 -> 1: delay min") for ln in head)
    assert any("clock offsets [s]: +0.0000 (reference), +0.3" in ln for ln in head)


def test_a_base_config_keeps_what_was_not_identified(ident, paper: Config) -> None:  # type: ignore[no-untyped-def]
    base = paper.replace({"controller.kv": 0.7, "spacing.headway": 0.9})
    cfg = loads(to_toml(ident, base))
    assert cfg.gain("kv") == (0.7,) * 4
    assert cfg.vehicles[1].headway == 0.9
    assert cfg.vehicles[1].tau == pytest.approx(TAUS[1], rel=0.05)
    assert [s.kind for s in cfg.leader.segments] == ["step", "half-sine", "brake-to-stop"]


def test_base_with_another_platoon_size_is_refused(ident, paper: Config) -> None:  # type: ignore[no-untyped-def]
    small = paper.replace({"platoon.vehicles": 3})
    with pytest.raises(InputError, match="the recording has 4 vehicles, the base config 3"):
        document(ident, small)


def test_dumps_round_trips_nested_tables_and_arrays_of_tables() -> None:
    doc = {
        "a": {"x": 1, "s": 'q"uote', "b": {"y": [1.5, 2.0], "flag": True}},
        "items": [{"k": 1, "inner": {"dist": "normal", "std": 0.1}}, {"k": 2}],
        "t": {"links": [{"from": 0, "to": 1}]},
    }
    assert tomllib.loads(dumps(doc, ["a comment"])) == doc


def test_cli_identify_writes_a_config_that_loads(noisy, tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bag = write_bag(noisy[0], tmp_path / "run.bag", "ros1")
    out = tmp_path / "identified.toml"
    assert (
        main(
            [
                "identify",
                str(bag),
                "--estimate-offsets",
                "-o",
                str(out),
                "--json",
                str(tmp_path / "i.json"),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "tau [s]" in printed
    assert "0->1" in printed
    cfg = load_config(out)
    assert cfg.vehicles[3].tau == pytest.approx(TAUS[3], rel=0.05)
    names = sorted(p.name for p in tmp_path.iterdir())  # and no temporary file left
    assert names == ["i.json", "identified.toml", "identified_leader.csv", "run.bag"]
    # The recorded leader is the scenario: simulating the identified config replays the run.
    (segment,) = cfg.leader.segments
    assert segment.kind == "trajectory"
    assert cfg.sim.duration == pytest.approx(DURATION, abs=0.1)
    assert cfg.sim.initial is not None
