"""The runtime does not import the simulator: a vehicle process loads no ``platoonlab.sim``."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "platoonlab"


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
        elif isinstance(node, ast.Import):
            names.extend(alias.name for alias in node.names)
    return names


@pytest.mark.parametrize("package", ["runtime", "gcs"])
def test_no_module_imports_the_simulator(package: str) -> None:
    found = [
        (path.name, name)
        for path in sorted((SRC / package).glob("*.py"))
        for name in _imports(path)
        if name == "platoonlab.sim" or name.startswith("platoonlab.sim.")
    ]
    assert not found, found


def test_a_vehicle_process_loads_no_simulator_module() -> None:
    code = (
        "import sys, platoonlab.runtime.vehicle, platoonlab.runtime.launch\n"
        "print(sorted(m for m in sys.modules if m.startswith('platoonlab.sim')))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300
    )
    assert out.stdout.strip() == "[]", out.stdout
