"""Finding rospy from the project's interpreter."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.ros1 import rosenv


def test_environment_variable_comes_first(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "rospy").mkdir()
    (tmp_path / "rospy" / "__init__.py").write_text("")
    monkeypatch.setenv(rosenv.ENV, str(tmp_path))
    monkeypatch.setenv("ROS_DISTRO", "noetic")
    found = rosenv.candidates()
    assert found[0] == str(tmp_path)
    assert found.index("/opt/ros/noetic/lib/python3/dist-packages") < found.index(
        "/usr/lib/python3/dist-packages"
    )
    assert rosenv.ros_path() == str(tmp_path)


def test_candidates_without_rospy_are_skipped(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(rosenv.ENV, str(tmp_path))  # exists, holds no rospy
    assert rosenv.ros_path() != str(tmp_path)
