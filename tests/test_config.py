"""The one config model: the paper's file as written, and one clear line for each bad input."""

from __future__ import annotations

import math
import re
import subprocess
import sys
from pathlib import Path

import pytest

import platoonlab
from platoonlab.config import Config
from platoonlab.control.params import LinearGains
from platoonlab.errors import ConfigError


def test_paper_config_is_accepted_as_written(paper_path: Path) -> None:
    # Table two_pf_parameters: N = 4, r = 2, tau = 0.9, h = 0.78, d = 0.6, kp = 0.1,
    # kv = 0.61, ka = 0.41 (the table wins over the text's 0.4), Δ = 0.05.
    cfg = platoonlab.load_config(paper_path)
    assert isinstance(cfg, Config)
    assert cfg.n == 4
    assert cfg.topology.neighbors == ((), (0,), (1, 0), (2, 1))
    assert cfg.delay == 0.05
    for v in cfg.vehicles:
        assert (v.tau, v.headway, v.standstill, v.length) == (0.9, 0.78, 0.6, 0.0)
        assert v.gains == LinearGains(kp=0.1, kv=0.61, ka=0.41)
    kinds = [s.kind for s in cfg.leader.segments]
    assert kinds == ["step", "half-sine", "brake-to-stop"]
    assert cfg.sim.duration == 60.0
    assert cfg.sim.dt == 0.01


def test_config_is_immutable(paper_path: Path) -> None:
    cfg = platoonlab.load_config(paper_path)
    with pytest.raises(Exception, match="frozen"):
        cfg.raw.comms.delay = 1.0  # type: ignore[misc]


def test_round_trip_through_dict(paper_path: Path) -> None:
    cfg = platoonlab.load_config(paper_path)
    again = platoonlab.parse(cfg.to_dict())
    assert again.raw == cfg.raw


def test_replace_by_dotted_path(paper_path: Path) -> None:
    cfg = platoonlab.load_config(paper_path)
    new = cfg.replace({"controller.kp": 0.2, "comms.delay": 0.1})
    assert new.gain("kp") == (0.2,) * 4
    assert new.delay == 0.1
    assert cfg.gain("kp") == (0.1,) * 4
    with pytest.raises(ConfigError, match=r"^controller\.kp: must be > 0, got -1"):
        cfg.replace({"controller.kp": -1.0})


def test_heterogeneous_overrides(paper_text: str) -> None:
    text = paper_text + "\n[[vehicles]]\nindex = 2\ntau = 0.5\nkp = 0.3\nheadway = 1.0\n"
    cfg = platoonlab.loads(text)
    assert cfg.vehicles[2].tau == 0.5
    assert cfg.vehicles[2].headway == 1.0
    assert cfg.vehicles[2].gains == LinearGains(kp=0.3, kv=0.61, ka=0.41)
    assert cfg.vehicles[1].tau == 0.9
    assert cfg.gain("kp") == (0.1, 0.1, 0.3, 0.1)


def test_explicit_neighbors(paper_text: str) -> None:
    text = paper_text.replace('topology = "mpf"\npredecessors = 2      # r', "").replace(
        "[platoon]\nvehicles = 4          # leader + 3 followers",
        '[platoon]\nvehicles = 4\nneighbors = { "1" = [0], "2" = [1, 0], "3" = [2, 1] }',
    )
    cfg = platoonlab.loads(text)
    assert cfg.topology.name == "explicit"
    assert cfg.topology.neighbors == ((), (0,), (1, 0), (2, 1))
    assert cfg.topology.is_mpf()


BAD = {
    "negative tau": (("tau = 0.9", "tau = -0.9"), r"^vehicle\.tau: must be >= 0\.001, got -0\.9$"),
    "negative kp": (("kp = 0.1", "kp = -0.1"), r"^controller\.kp: must be > 0, got -0\.1$"),
    "predecessors >= vehicles": (
        ("predecessors = 2", "predecessors = 4"),
        r"^platoon\.predecessors: must be < platoon\.vehicles \(4\), got 4$",
    ),
    "unknown key": (("kp = 0.1", "kp = 0.1\nkpp = 0.2"), r"^controller\.kpp: unknown key$"),
    "unknown section": (("[sim]", "[simm]"), r"^simm: unknown key"),
    "wrong type": (("vehicles = 4", 'vehicles = "4"'), r"^platoon\.vehicles: must be an integer"),
    "bool for number": (("kv = 0.61", "kv = true"), r"^controller\.kv: must be a number"),
    "negative delay": (("delay = 0.05", "delay = -0.05"), r"^comms\.delay: must be >= 0"),
    "unknown topology": (('topology = "mpf"', 'topology = "ring"'), r"^platoon\.topology: unknown"),
    "unknown segment": (
        ('kind = "step"', 'kind = "stair"'),
        r"^leader\.segments\[0\]\.kind: unknown segment kind 'stair' \(known: brake-to-stop,",
    ),
    "segment typo": (("value = 0.1", "valeu = 0.1"), r"^leader\.segments\[0\]\.valeu: unknown key"),
    "rate above 1/dt": (
        ("ka = 0.41\n\n[comms]", "ka = 0.41\nrate = 200.0\n\n[comms]"),
        r"^controller\.rate: must be <= 1/sim\.dt \(100 Hz\), got 200$",
    ),
    "unknown controller": (('kind = "linear"', 'kind = "pid"'), r"^controller\.kind: unknown"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_config_names_the_field(paper_text: str, case: str) -> None:
    (old, new), pattern = BAD[case]
    assert old in paper_text
    with pytest.raises(ConfigError, match=pattern):
        platoonlab.loads(paper_text.replace(old, new, 1))


def test_empty_and_not_toml() -> None:
    with pytest.raises(ConfigError, match="the config is empty"):
        platoonlab.loads("  \n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        platoonlab.loads("this is = = not toml")


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="no such config file"):
        platoonlab.load_config(tmp_path / "nope.toml")


def test_override_index_out_of_range(paper_text: str) -> None:
    with pytest.raises(ConfigError, match=r"^vehicles\[0\]\.index: must be < platoon\.vehicles"):
        platoonlab.loads(paper_text + "\n[[vehicles]]\nindex = 7\ntau = 1.0\n")


def test_trajectory_file_must_exist(tmp_path: Path, paper_text: str) -> None:
    text = paper_text + '\n[[leader.segments]]\nkind = "trajectory"\nfile = "missing.csv"\n'
    path = tmp_path / "c.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"^leader\.segments\[3\]\.file: no such file"):
        platoonlab.load_config(path)


def test_cli_bad_config_is_one_line_exit_2(tmp_path: Path, paper_text: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(paper_text.replace("tau = 0.9", "tau = -0.9"))
    proc = subprocess.run(
        [sys.executable, "-m", "platoonlab", "analyze", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip() == "platoonlab: vehicle.tau: must be >= 0.001, got -0.9"
    assert proc.stdout == ""


NON_FINITE_PATHS = {
    "controller.kp": "controller.kp",
    "comms.delay": "comms.delay",
    "sim.dt": "sim.dt",
    "leader.segments[1].omega": "leader.segments[1].omega",
    "vehicle.accel_limits": "vehicle.accel_limits[0]",
}


@pytest.mark.parametrize("value", [math.inf, -math.inf, math.nan])
@pytest.mark.parametrize("path", sorted(NON_FINITE_PATHS))
def test_non_finite_anywhere_is_refused(paper_path: Path, path: str, value: float) -> None:
    cfg = platoonlab.load_config(paper_path)
    new = [value, 1.0] if path == "vehicle.accel_limits" else value
    with pytest.raises(ConfigError, match=rf"^{re.escape(NON_FINITE_PATHS[path])}: must be finite"):
        cfg.replace({path: new})


def test_non_finite_in_overrides_and_unknown_tables(paper_text: str) -> None:
    with pytest.raises(ConfigError, match=r"^vehicles\[0\]\.kv: must be finite, got nan$"):
        platoonlab.loads(paper_text + "\n[[vehicles]]\nindex = 1\nkv = nan\n")
    with pytest.raises(ConfigError, match=r"^fallback\.kp: must be finite, got inf$"):
        platoonlab.loads(paper_text + "\n[fallback]\nkind = 'acc'\nkp = inf\n")
    with pytest.raises(ConfigError, match=r"^runtime\.time_scale: must be finite"):
        platoonlab.loads(paper_text + "\n[runtime]\ntime_scale = inf\n")


@pytest.mark.parametrize(
    ("path", "value", "rule"),
    [
        ("controller.kp", 1.8e19, r"must be within ±1e\+06"),
        ("vehicle.tau", 1e-9, r"must be >= 0\.001"),
        ("comms.delay", 1e9, r"must be <= 60"),
        ("sim.duration", 2**63 - 1, r"must be <= 1e\+07"),
        ("sim.dt", 1e-12, r"must be >= 1e-06"),
        ("spacing.headway", 1e6, r"must be <= 100"),
        ("platoon.vehicles", 10**6, r"must be <= 10000"),
        ("comms.rate", 1e300, r"must be <= 1e\+06"),
    ],
)
def test_astronomic_values_are_refused(
    paper_path: Path, path: str, value: float, rule: str
) -> None:
    cfg = platoonlab.load_config(paper_path)
    with pytest.raises(ConfigError, match=rf"^{re.escape(path)}: {rule}"):
        cfg.replace({path: value})


def test_user_controller_gains_are_bounded(tmp_path: Path) -> None:
    examples = Path(__file__).parents[1] / "examples"
    text = (examples / "custom_controller.toml").read_text(encoding="utf-8")
    (tmp_path / "my_controller.py").write_text(
        (examples / "my_controller.py").read_text(encoding="utf-8"), encoding="utf-8"
    )
    path = tmp_path / "c.toml"
    path.write_text(text.replace("kd = 0.7", "kd = 1e30", 1), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"^controller\.kd: must be within ±1e\+06"):
        platoonlab.load_config(path)


def test_keys_with_control_characters_stay_on_one_line(paper_text: str) -> None:
    with pytest.raises(ConfigError) as info:
        platoonlab.loads(paper_text + '\n[experiment]\n"a\\u001eb" = 1\n')
    assert len(str(info.value).splitlines()) == 1
    assert str(info.value).startswith('experiment."a\\u001eb": unknown key')


def test_directory_as_config(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="is a directory"):
        platoonlab.load_config(tmp_path)


@pytest.mark.parametrize("value", ['"short-secret"', "12345"])
def test_a_rejected_runtime_key_is_not_echoed(value: str) -> None:
    # Issue 13 item 8: no output ever contains a key, error lines included.
    text = Path("examples/paper_tpf.toml").read_text() + f"\n[runtime]\nkey = {value}\n"
    with pytest.raises(ConfigError, match=r"runtime\.key") as err:
        platoonlab.loads(text)
    assert value.strip('"') not in str(err.value)


def test_truth_rate_must_sample_faster_than_the_range_sensor_times_out(paper_text: str) -> None:
    # A simulated range sensor extrapolates the predecessor's truth for at most gap_timeout:
    # a truth period of 0.5 s or more would lose the gap between two samples.
    ok = platoonlab.loads(paper_text + "\n[runtime]\ntruth_rate = 2.5\n")
    assert ok.runtime.truth_rate == 2.5
    with pytest.raises(ConfigError, match=r"^runtime\.truth_rate: its period \(0\.5 s\) must be"):
        platoonlab.loads(paper_text + "\n[runtime]\ntruth_rate = 2.0\n")
