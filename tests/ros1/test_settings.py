"""The ``[ros1]`` table: defaults, per-robot overrides, one named line per bad input."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.config import load_config
from platoonlab.errors import ConfigError
from platoonlab.ros1 import settings
from platoonlab.ros1.settings import Ros1Section

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def test_defaults_are_the_paper_magni() -> None:
    r = settings.robot(Ros1Section(), 0, 4)
    assert r.namespace == "/robot1"
    assert (r.cmd_vel, r.odom, r.imu, r.scan) == (
        "/robot1/cmd_vel", "/robot1/odom", "/robot1/imu", "/robot1/scan",
    )  # fmt: skip
    assert r.lidar_offset == 0.2  # the paper: LIDAR 0.2 m behind the front
    assert r.max_speed == 1.0  # the paper: a Magni reaches 1 m/s
    assert settings.robot(Ros1Section(), 3, 4).namespace == "/robot4"


def test_overrides_per_robot_and_absolute_names() -> None:
    sec = settings.section_of(
        {
            "ros1": {
                "namespace": "magni_{i}",
                "scan": "/front_lidar/scan",
                "robots": [{"index": 2, "namespace": "/c", "scan_center": 3.14159}],
            }
        }
    )
    r1 = settings.robot(sec, 1, 4)
    assert r1.namespace == "/magni_1"
    assert r1.odom == "/magni_1/odom"
    assert r1.scan == "/front_lidar/scan"
    r2 = settings.robot(sec, 2, 4)
    assert (r2.namespace, r2.cmd_vel, r2.scan_center) == ("/c", "/c/cmd_vel", 3.14159)


@pytest.mark.parametrize(
    ("table", "message"),
    [
        ({"lidar_ofset": 0.2}, "ros1.lidar_ofset: unknown key"),
        ({"lidar_offset": -0.1}, "ros1.lidar_offset: must be >= 0, got -0.1"),
        ({"scan_reduce": "mean"}, "ros1.scan_reduce: must be one of"),
        (
            {"watchdog_timeout": 0.19},
            "ros1.watchdog_timeout: timeout + 1/rate must be < 0.2 s, got 0.19 + 0.02",
        ),
        (
            {"robots": [{"index": 1}, {"index": 1}]},
            "ros1.robots[1].index: vehicle 1 is given twice",
        ),
    ],
)
def test_bad_tables_name_the_field(table: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigError, match=r"^" + message.replace("[", r"\[").replace("+", r"\+")):
        settings.section_of({"ros1": table})


def test_bad_indices_and_namespaces() -> None:
    sec = settings.section_of({"ros1": {"robots": [{"index": 7}]}})
    with pytest.raises(ConfigError, match=r"ros1.robots\[0\].index: must be < platoon.vehicles"):
        settings.robot(sec, 0, 4)
    with pytest.raises(ConfigError, match=r"ros1: vehicle index must be in 0\.\.3, got 4"):
        settings.robot(Ros1Section(), 4, 4)
    bad = settings.section_of({"ros1": {"namespace": "/r{n}"}})
    with pytest.raises(ConfigError, match=r"ros1\.namespace: only \{i\} and \{k\}"):
        settings.robot(bad, 0, 4)


def test_the_table_is_read_with_the_platoon_config(tmp_path: Path) -> None:
    path = tmp_path / "robots.toml"
    text = PAPER.read_text(encoding="utf-8") + '\n[ros1]\nnamespace = "/magni{k}"\n'
    path.write_text(text, encoding="utf-8")
    config = load_config(path)
    assert config.n == 4
    assert settings.robot(config.ros1, 0, config.n).namespace == "/magni1"
    path.write_text(text + "watchdog_timeout = 0.19\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"^ros1\.watchdog_timeout: timeout \+ 1/rate"):
        load_config(path)
