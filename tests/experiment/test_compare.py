"""Compare: a recording against the simulation of its own config.

The synthetic experiment (tests/experiment/synth_platoon.py) runs the config's own law
(control/linear.py) on the exact ZOH lag (model/lag.py), the same model as the simulator,
so the replay must reproduce it down to the sensor noise: the speed difference's RMSE is
the speed noise (0.01 m/s) and the spacing error's that of gap noise and h times the speed
noise (sqrt(0.02^2 + (0.78 * 0.01)^2) = 0.0215 m). A wrong model (every tau = 0.4 s
instead of 0.7..1.1 s) must show up clearly in the speeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from synth_platoon import DURATION, NOISE, TAUS, platoon, record

from platoonlab.cli import main
from platoonlab.config import Config
from platoonlab.experiment.align import align, resample
from platoonlab.experiment.compare import compare
from platoonlab.experiment.tracks import Recording, VehicleTrack
from platoonlab.io.recording_reader import read_recording
from platoonlab.io.recording_writer import write_bag

SPACING_NOISE = float(np.hypot(NOISE["gap"], 0.78 * NOISE["v"]))  # [m]


def _own(paper: Config) -> Config:
    return paper.replace(
        {
            "vehicles": [{"index": i, "tau": t} for i, t in enumerate(TAUS)],
            "experiment.preset": "ros",
            "experiment.clock_offsets": "estimate",
            "sim.duration": DURATION,
        }
    )


@pytest.fixture(scope="module")
def bag(tmp_path_factory: pytest.TempPathFactory, noisy) -> Path:  # type: ignore[no-untyped-def]
    """The noisy run as one ROS 1 bag (the formats themselves are tested in test_identify)."""
    return write_bag(noisy[0], tmp_path_factory.mktemp("compare") / "run.bag", "ros1")


def _run(cfg: Config, path: Path):  # type: ignore[no-untyped-def]
    rec = read_recording(path, cfg.experiment, n=cfg.n)
    return compare(cfg, align(rec, cfg.experiment), source=str(path))


def test_own_config_reproduces_the_run_to_the_sensor_noise(paper: Config, bag: Path) -> None:
    result = _run(_own(paper), bag)
    for vc in result.vehicles:
        assert vc.rmse["speed"] < 1.3 * NOISE["v"]
        assert vc.rmse["position"] < 0.05
        if vc.vehicle > 0:
            assert vc.rmse["spacing_error"] < 1.3 * SPACING_NOISE
    assert result.leader_source == "the derivative of its speed set-point"
    np.testing.assert_allclose(result.offsets, [0.0, 0.3, -0.2, 0.5], atol=2e-3)


def test_a_wrong_lag_shows_in_the_speeds(paper: Config, bag: Path) -> None:
    wrong = _own(paper).replace({"vehicles": [{"index": i, "tau": 0.4} for i in range(4)]})
    right = _run(_own(paper), bag)
    bad = _run(wrong, bag)
    for r, b in zip(right.vehicles, bad.vehicles, strict=True):
        # the lag decides how the speeds rise; the spacing errors, relative quantities, can
        # hide a lag that is wrong for every vehicle alike
        assert b.rmse["speed"] > 3.0 * r.rmse["speed"]


def test_report_table_and_json_name_every_vehicle(paper: Config, bag: Path) -> None:
    result = _run(_own(paper), bag)
    text = str(result)
    assert "spacing err. [m]" in text
    assert len([ln for ln in text.splitlines() if ln.strip()[:1].isdigit()]) == 4
    doc = json.loads(json.dumps(result.to_dict()))
    assert [v["vehicle"] for v in doc["vehicles"]] == [0, 1, 2, 3]
    assert len(doc["string_stability"]["empirical_peak"]) == 2


def _cli(capsys: pytest.CaptureFixture[str], *args: str) -> tuple[int, str, str]:
    """``platoonlab ARGS`` in this process (tests/io/test_recording_reader.py runs it as one)."""
    code = main(list(args))
    out = capsys.readouterr()
    return code, out.out, out.err


def _config_file(cfg: Config, tmp: Path) -> Path:
    from platoonlab.experiment.identified import dumps

    path = tmp / "platoon.toml"
    path.write_text(dumps(cfg.to_dict()), encoding="utf-8")
    return path


def test_cli_writes_json_and_figures(
    paper: Config, bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"
    code, stdout, stderr = _cli(
        capsys, "compare", str(_config_file(_own(paper), tmp_path)), str(bag), "-o", str(out)
    )
    assert code == 0, stderr
    assert "vehicle" in stdout
    names = sorted(p.name for p in out.iterdir())
    assert names == [
        "comparison.json",
        "spacing_error_overlay.png",
        "spacing_error_side_by_side.png",
        "states_overlay.png",
        "states_side_by_side.png",
        "string_stability.png",
    ]  # and no temporary file left behind
    doc = json.loads((out / "comparison.json").read_text())
    assert doc["clock_offset_methods"] == ["reference", "range", "range", "range"]


def test_plot_returns_the_commands_figures_and_writes_nothing(
    paper: Config, bag: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from matplotlib.figure import Figure

    monkeypatch.chdir(tmp_path)
    figures = _run(_own(paper), bag).plot()
    assert sorted(figures) == [
        "spacing_error_overlay",
        "spacing_error_side_by_side",
        "states_overlay",
        "states_side_by_side",
        "string_stability",
    ]  # the stems compare -o writes
    assert all(isinstance(f, Figure) for f in figures.values())
    assert list(tmp_path.iterdir()) == []


def test_cli_missing_topic_is_one_line_and_writes_nothing(
    paper: Config, bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = _own(paper).replace({"experiment.range": {"topic": "{ns}/sonar", "field": "range"}})
    out = tmp_path / "out"
    code, _, stderr = _cli(
        capsys, "compare", str(_config_file(cfg, tmp_path)), str(bag), "-o", str(out)
    )
    assert code == 2
    lines = stderr.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith(
        "platoonlab: experiment.range.topic: no topic '/robot1/sonar' in the recording"
        " (it has /robot1/cmd_vel, /robot1/imu, /robot1/odom, /robot2/cmd_vel,"
    )
    assert not out.exists()


def test_noise_free_csv_matches_the_simulator_to_the_millimetre(
    paper: Config, tmp_path: Path
) -> None:
    # Two independent implementations of the same platoon: the test's loop
    # (synth_platoon.py) and the compiled engine (sim/). Only v, u and the range are
    # written: positions and accelerations are derived (and the report says so).
    truth = platoon(paper, duration=20.0)
    rows = ["t,vehicle,v,u,gap"]
    for k in range(truth.t.size):
        for i in range(paper.n):
            gap = "" if i == 0 else f"{truth.gap[k, i]:.9f}"
            rows.append(f"{truth.t[k]:.3f},{i},{truth.v[k, i]:.9f},{truth.u[k, i]:.9f},{gap}")
    path = tmp_path / "run.csv"
    path.write_text("\n".join(rows) + "\n", encoding="utf-8")
    result = _run(paper, path)
    for vc in result.vehicles:
        assert vc.rmse["position"] < 1e-3
        assert vc.rmse["speed"] < 1e-3
        if vc.vehicle > 0:
            assert vc.rmse["spacing_error"] < 1e-3
    assert any("acceleration (derivative of the speed)" in x for x in result.notes)


def test_leader_without_command_is_replayed_through_its_lag(paper: Config) -> None:
    # No u_0 recorded: u_0 = tau a_0' + a_0 (eq. vehicel_model) from the measured a_0.
    truth = platoon(paper, duration=20.0)
    rec, _ = record(truth)
    lead = rec.vehicles[0]
    no_u = VehicleTrack(0, {k: s for k, s in lead.signals.items() if k != "u"})
    rec = Recording((no_u, *rec.vehicles[1:]))
    result = compare(paper, resample(rec, 50.0))
    assert result.leader_source.startswith("its measured acceleration through its lag")
    for vc in result.vehicles:
        assert vc.rmse["speed"] < 5e-3


def test_the_leader_object_replays_exactly_as_the_identify_csv(
    paper: Config, bag: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    # compare gives the recorded leader to the simulator as an object; identify -o writes
    # the same held command as a trajectory CSV. Both drive the simulator to the last bit.
    import tempfile

    from platoonlab.experiment.compare import replay, simulate_replay
    from platoonlab.scenario import time_grid
    from platoonlab.sim import simulate

    cfg = _own(paper)
    aligned = align(read_recording(bag, cfg.experiment, n=cfg.n), cfg.experiment)
    with_file = replay(cfg, aligned, str(tmp_path / "leader.csv"))
    (tmp_path / "leader.csv").write_text(with_file.csv, encoding="utf-8")
    from_csv = simulate(cfg.replace(with_file.updates))
    plan = replay(cfg, aligned)
    own = cfg.replace(plan.updates)
    assert own.leader.segments == ()  # the object replaces them
    from_object = simulate(
        own, leader=plan.command.profile(time_grid(own.sim.duration, own.sim.dt))
    )
    for name in ("p", "v", "a", "u", "mode"):
        np.testing.assert_array_equal(getattr(from_object, name), getattr(from_csv, name))
    assert float(np.abs(from_csv.v[:, 0]).max()) > 1.0  # the leader did move

    # What compare uses: the same run on the experiment's grid, and no file written.
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    sim, how = simulate_replay(cfg, aligned)
    assert list(scratch.iterdir()) == []
    assert how == with_file.source == "the derivative of its speed set-point"
    t = aligned.t - aligned.t[0]
    speed = np.column_stack([np.interp(t, from_csv.t, from_csv.v[:, i]) for i in range(cfg.n)])
    np.testing.assert_array_equal(sim.speed, speed)
