"""Find the robot's ROS 1 Python client (rospy) from the interpreter that runs platoonlab.

platoonlab (and rosbags) need Python >= 3.11, while ROS 1 installs rospy for the
distribution's own Python (Noetic: 3.8 in ``/opt/ros/noetic/lib/python3/dist-packages``;
Debian 12: 3.11 in ``/usr/lib/python3/dist-packages``). rospy, genpy, the generated message
classes and rosbag are pure Python, so the bridge imports them into the project's
interpreter: :func:`import_rospy` *appends* the ROS directories to ``sys.path`` -- after the
project's own site-packages, which therefore always win (numpy, yaml, ... stay the
project's) -- and never runs their ``.pth`` files.

Where it looks, first hit wins: already importable; ``$PLATOONLAB_ROS_PYTHONPATH``
(``os.pathsep``-separated); ``/opt/ros/$ROS_DISTRO/lib/python3/dist-packages``; any
``/opt/ros/*/lib/python3/dist-packages``; ``/usr/lib/python3/dist-packages`` (Debian).
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from platoonlab.errors import PlatoonlabError

ENV = "PLATOONLAB_ROS_PYTHONPATH"


class RosMissingError(PlatoonlabError, ImportError):
    """rospy (ROS 1's Python client) is not installed where we look."""


def candidates() -> list[str]:
    """Directories that may hold rospy, in the order they are tried."""
    found = [p for p in os.environ.get(ENV, "").split(os.pathsep) if p]
    distro = os.environ.get("ROS_DISTRO")
    if distro:
        found.append(f"/opt/ros/{distro}/lib/python3/dist-packages")
    found += sorted(str(p) for p in Path("/opt/ros").glob("*/lib/python3/dist-packages"))
    found.append("/usr/lib/python3/dist-packages")
    unique: list[str] = []
    for p in found:
        if p not in unique:
            unique.append(p)
    return unique


def ros_path() -> str | None:
    """The first candidate directory that holds ``rospy`` (None: not installed)."""
    for p in candidates():
        if (Path(p) / "rospy" / "__init__.py").is_file():
            return p
    return None


def import_rospy() -> ModuleType:
    """``rospy``, importing it from the ROS installation if it is not on the path yet."""
    try:
        return importlib.import_module("rospy")
    except ImportError:
        pass
    where = ros_path()
    if where is None:
        raise RosMissingError(
            "rospy: not found (install ROS 1: Debian python3-rospy, or Noetic's"
            f" ros-noetic-ros-comm; or set {ENV} to the directory that holds rospy)"
        )
    if where not in sys.path:
        sys.path.append(where)
    return importlib.import_module("rospy")


def message_types() -> tuple[Any, Any, Any, Any]:
    """The generated classes ``Twist``, ``Odometry``, ``Imu``, ``LaserScan`` (after rospy)."""
    geometry = importlib.import_module("geometry_msgs.msg")
    nav = importlib.import_module("nav_msgs.msg")
    sensor = importlib.import_module("sensor_msgs.msg")
    return geometry.Twist, nav.Odometry, sensor.Imu, sensor.LaserScan
