"""The bridge's command line: bad inputs are one line on stderr and status 2, before ROS."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.ros1 import bridge

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def write(tmp_path: Path, extra: str) -> Path:
    path = tmp_path / "c.toml"
    path.write_text(PAPER.read_text(encoding="utf-8") + extra, encoding="utf-8")
    return path


RUNTIME = '\n[runtime]\nkey = "0123456789abcdef"\n'


@pytest.mark.parametrize(
    ("extra", "argv", "message"),
    [
        (RUNTIME, ["--vehicle", "1"], "runtime.vehicle_listen: the bridge must know"),
        (RUNTIME + "time_scale = 3.0\n", ["--vehicle", "1"], "runtime.time_scale: must be 1"),
        (RUNTIME, ["--vehicle", "9"], "ros1: vehicle index must be in 0..3, got 9"),
        (RUNTIME + "\n[ros1]\nlidar_offset = -1.0\n", ["--vehicle", "0"], "ros1.lidar_offset"),
        ("", ["--vehicle", "0", "--connect", "tcp/127.0.0.1:1"], "runtime.key: not set"),
    ],
)
def test_bad_input_is_one_line(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    extra: str,
    argv: list[str],
    message: str,
) -> None:
    monkeypatch.delenv("PLATOONLAB_KEY", raising=False)
    code = bridge.cli([str(write(tmp_path, extra)), *argv])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("platoonlab-ros1-bridge: ")
    assert message in err
    assert err.count("\n") == 1


def test_endpoints_default_to_the_runtime_section(tmp_path: Path) -> None:
    from platoonlab.config import load_config

    extra = RUNTIME + (
        'gcs_listen = "tcp/127.0.0.1:7000"\n'
        'vehicle_listen = ["tcp/127.0.0.1:7001", "tcp/127.0.0.1:7002",'
        ' "tcp/127.0.0.1:7003", "tcp/127.0.0.1:7004"]\n'
    )
    config = load_config(write(tmp_path, extra))
    assert bridge.endpoints(config, 2, []) == ["tcp/127.0.0.1:7003", "tcp/127.0.0.1:7000"]
    assert bridge.endpoints(config, 2, ["tcp/10.0.0.2:7447"]) == ["tcp/10.0.0.2:7447"]
