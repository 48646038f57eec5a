"""Shared fixtures (the paper's config) and the ``serial`` marker.

``make test`` runs the suite in two passes: the tests marked ``serial`` alone, one at a time,
and all the others spread over the cores (pytest-xdist). A test is ``serial`` when it runs
real-time processes (vehicles at 10/50 Hz, the GCS and its browser, a ROS graph) or times a
signal against a running process: beside another test on a 2-core machine those see late
deadlines that are not theirs. The marker is given here, by folder or module, so a new test
in those places is serial without having to remember it; elsewhere, mark a test
``@pytest.mark.serial`` (``process`` tests are serial too).
"""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_tpf.toml"
TESTS = ROOT / "tests"

SERIAL_FOLDERS = frozenset({"runtime", "gcs", "ros1"})
"""Folders of tests/ whose every test is serial: launched vehicles, GCS + Chromium, ROS."""
SERIAL_MODULES = frozenset(
    {
        "commands/test_cli_launch_inputs.py",  # launches vehicles
        "commands/test_cli_sweep_inputs.py",  # Ctrl-C against a running sweep's workers
        "experiment/test_launch_compare.py",  # launches vehicles, compares with simulate
        "io/test_bags.py",  # SIGKILLs a bag writer mid-write
        "sweep/test_sweep.py",  # parent-death and SIGINT of worker processes
        "test_interrupt.py",  # SIGINT at chosen moments of a subprocess
    }
)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Mark the tests of :data:`SERIAL_FOLDERS` / :data:`SERIAL_MODULES` and every
    ``process`` test ``serial``."""
    del config
    for item in items:
        rel = item.path.relative_to(TESTS).as_posix() if item.path.is_relative_to(TESTS) else ""
        if (
            rel.split("/", 1)[0] in SERIAL_FOLDERS
            or rel in SERIAL_MODULES
            or item.get_closest_marker("process") is not None
        ):
            item.add_marker(pytest.mark.serial)


@pytest.fixture
def paper_path() -> Path:
    """examples/paper_tpf.toml: the paper's table two_pf_parameters."""
    return PAPER


@pytest.fixture
def paper_text() -> str:
    return PAPER.read_text(encoding="utf-8")
