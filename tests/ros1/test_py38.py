"""The robot-side code runs on a ROS Noetic robot's Python 3.8.

``convert``, ``watchdog`` and the ``world`` node import nothing but the standard library
(and rospy); every module of the package parses as Python 3.8 and defers annotations. When a
``python3.8`` is installed the robot-side modules are also executed by it.
"""

from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[2] / "src" / "platoonlab" / "ros1"
ROBOT_SIDE = ("convert.py", "watchdog.py", "world.py")


@pytest.mark.parametrize("path", sorted(PKG.glob("*.py")), ids=lambda p: p.name)
def test_parses_as_python_38_with_deferred_annotations(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"), feature_version=(3, 8))
    futures = [n for n in tree.body if isinstance(n, ast.ImportFrom) and n.module == "__future__"]
    assert any(a.name == "annotations" for n in futures for a in n.names), path.name


@pytest.mark.parametrize("name", ROBOT_SIDE)
def test_robot_side_imports_only_the_standard_library(name: str) -> None:
    tree = ast.parse((PKG / name).read_text(encoding="utf-8"))
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {a.name.split(".")[0] for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    ros = {"rospy", "geometry_msgs", "nav_msgs", "sensor_msgs"}
    stdlib = {"__future__", "argparse", "enum", "importlib", "math", "random", "sys"}
    stdlib |= {"threading", "time", "typing"}
    assert imported <= stdlib | {"collections"} | ros, imported - stdlib - ros


PROBE = """
import importlib.util, math, sys
def load(name):
    spec = importlib.util.spec_from_file_location(name, sys.argv[1] + "/" + name + ".py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod
convert, watchdog, world = load("convert"), load("watchdog"), load("world")
ranges = world.scan_ranges(0.8, world.WIDTH, 0.0, __import__("random").Random(0))
r = convert.front_range(-math.pi, 2 * math.pi / world.RAYS, ranges, 0.15, 12.0)
w = watchdog.Watchdog(0.15)
w.command(0.0, 0.4)
print(sys.version_info[:2], round(r, 9), w.output(0.1)[0], w.output(0.2)[0])
"""


def python38() -> str | None:
    """A working Python 3.8 interpreter (on PATH, or a pyenv build), if there is one."""
    found = [shutil.which("python3.8")]
    found += [str(p) for p in sorted(Path.home().glob(".pyenv/versions/3.8*/bin/python3.8"))]
    for exe in filter(None, found):
        ok = subprocess.run([exe, "-c", "import sys"], capture_output=True, check=False)
        if ok.returncode == 0:
            return exe
    return None


def test_robot_side_runs_under_python_38() -> None:
    py38 = python38()
    if py38 is None:
        pytest.skip("no Python 3.8 installed (the parse test above still holds)")
    out = subprocess.run(
        [py38, "-c", PROBE, str(PKG)], capture_output=True, text=True, check=False, timeout=60
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["(3,", "8)", "0.8", "0.4", "0.0"]
