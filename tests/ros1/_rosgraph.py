"""Real ROS 1 processes for the bridge tests: a rosmaster on loopback, the world, rosbag.

Everything is started here, from a clean machine: a ``rosmaster`` on a free port of
127.0.0.1 (``ROS_MASTER_URI``, ``ROS_IP`` and private ``ROS_HOME`` / ``ROS_LOG_DIR``), the
world node with the robot's own Python (``/usr/bin/python3``, Debian's rospy), the bridges
and ``rosbag record`` with the project's interpreter / ROS's own tool. Each process is
stopped by its own id (the rosbag wrapper with its session, so ``record`` closes the bag).
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import xmlrpc.client
from collections.abc import Sequence
from pathlib import Path

import pytest

from platoonlab.ros1 import rosenv

ROBOT_PYTHON = "/usr/bin/python3"
WORLD = Path(__file__).resolve().parents[2] / "src" / "platoonlab" / "ros1" / "world.py"


def missing() -> str | None:
    """Why the ROS tests cannot run here (None: they can)."""
    for tool in ("rosmaster", "rosbag"):
        if shutil.which(tool) is None:
            return f"{tool} not installed (apt-get install python3-rosmaster python3-rosbag)"
    if rosenv.ros_path() is None:
        return "rospy not installed (apt-get install python3-rospy)"
    probe = subprocess.run(
        [ROBOT_PYTHON, "-c", "import rospy, geometry_msgs.msg, nav_msgs.msg, sensor_msgs.msg"],
        capture_output=True,
        check=False,
    )
    if probe.returncode != 0:
        return "the ROS message packages are missing (python3-geometry-msgs, -nav-msgs, ...)"
    return None


def require_ros() -> None:
    """Skip when ROS 1 is missing -- except on CI (``CI=true``), where that is a failure."""
    why = missing()
    if why is None:
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"ROS 1 is required on CI: {why}")
    pytest.skip(f"ROS 1 not available: {why}")


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        port: int = s.getsockname()[1]
        return port


class RosGraph:
    """A rosmaster and the processes started against it (stopped in reverse order)."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self.port = free_port()
        self.env = dict(os.environ)
        self.env.update(
            ROS_MASTER_URI=f"http://127.0.0.1:{self.port}",
            ROS_IP="127.0.0.1",
            ROS_HOSTNAME="127.0.0.1",
            ROS_HOME=str(root / "ros_home"),
            ROS_LOG_DIR=str(root / "ros_log"),
            PYTHONUNBUFFERED="1",
        )
        self.procs: list[tuple[str, subprocess.Popen[bytes], bool]] = []

    def start(
        self, name: str, argv: Sequence[str], *, session: bool = False
    ) -> subprocess.Popen[bytes]:
        log = (self.root / f"{name}.log").open("wb")
        proc = subprocess.Popen(
            list(argv), env=self.env, stdout=log, stderr=subprocess.STDOUT,
            start_new_session=session,
        )  # fmt: skip
        self.procs.append((name, proc, session))
        return proc

    def __enter__(self) -> RosGraph:
        self.start("rosmaster", ["rosmaster", "--core", "-p", str(self.port)])
        self.wait_master()
        return self

    def wait_master(self, timeout: float = 20.0) -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", self.port)) == 0:
                    return
            time.sleep(0.1)
        raise RuntimeError("rosmaster did not come up")

    def world(self, args: Sequence[str]) -> subprocess.Popen[bytes]:
        return self.start("world", [ROBOT_PYTHON, str(WORLD), *args])

    def bridge(self, config: Path, index: int) -> subprocess.Popen[bytes]:
        argv = [
            sys.executable,
            "-m",
            "platoonlab.ros1.bridge",
            str(config),
            "--vehicle",
            str(index),
        ]
        return self.start(f"bridge{index}", argv)

    def record(self, bag: Path, topics: Sequence[str]) -> subprocess.Popen[bytes]:
        return self.start("rosbag", ["rosbag", "record", "-O", str(bag), *topics], session=True)

    def topics(self) -> set[str]:
        """Topics with a publisher, from the master's own XML-RPC API (no rostopic needed)."""
        master = xmlrpc.client.ServerProxy(self.env["ROS_MASTER_URI"])
        code, _, published = master.getPublishedTopics("/platoonlab_test", "")
        return {name for name, _ in published} if code == 1 else set()

    def wait_topics(self, wanted: set[str], timeout: float = 30.0) -> None:
        end = time.monotonic() + timeout
        while not wanted <= self.topics():
            if time.monotonic() > end:
                raise RuntimeError(f"topics never appeared: {sorted(wanted - self.topics())}")
            time.sleep(0.2)

    def stop(self, proc: subprocess.Popen[bytes], session: bool = False) -> None:
        if proc.poll() is not None:
            return
        if session:
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def __exit__(self, *exc: object) -> None:
        for _, proc, session in reversed(self.procs):
            self.stop(proc, session)

    def log(self, name: str) -> str:
        return (self.root / f"{name}.log").read_text(errors="replace")
