"""The config package's dependency rule (its docstring): config imports no subsystem.

Three checks: the imports written in ``src/platoonlab/config/*.py`` (parsed, so that an
import inside a function counts too) stay within an allow-list; importing the package in a
fresh interpreter loads no subsystem module; and no module outside the package imports a
private name of it (``config._validation`` was imported by four subsystems).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src"
PACKAGE = SRC / "platoonlab" / "config"
SUBSYSTEMS = (
    "analysis",
    "commands",
    "comms",
    "experiment",
    "gcs",
    "io",
    "plot",
    "ros1",
    "runtime",
    "sim",
    "sumo",
    "sweep",
)
ALLOWED = (
    "platoonlab.config",
    "platoonlab.bounds",
    "platoonlab.topology",
    "platoonlab.control.registry",
    "platoonlab.errors",
    "platoonlab.plugins",
    "platoonlab.redact",
)


def _imports(path: Path) -> Iterator[tuple[int, str]]:
    """(line, absolute dotted name) of every import in ``path``, relative ones resolved.

    ``from a.b import c`` gives ``a.b.c``: ``c`` may be a module (``from platoonlab.control
    import registry``) or a name in ``a.b``; either way it lies within ``a.b``.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    package = "platoonlab.config"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.rsplit(".", node.level - 1)[0] if node.level > 1 else package
                module = f"{base}.{node.module}" if node.module else base
            else:
                module = node.module or ""
            for alias in node.names:
                yield node.lineno, f"{module}.{alias.name}"


def _within(module: str, prefix: str) -> bool:
    return module == prefix or module.startswith(prefix + ".")


def test_the_parser_sees_relative_and_nested_imports(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "from . import base\nfrom platoonlab import sim\n"
        "def f():\n    import platoonlab.ros1.settings\n",
        encoding="utf-8",
    )
    assert [m for _, m in _imports(probe)] == [
        "platoonlab.config.base",
        "platoonlab.sim",
        "platoonlab.ros1.settings",
    ]


@pytest.mark.parametrize("path", sorted(PACKAGE.glob("*.py")), ids=lambda p: p.name)
def test_config_modules_import_no_subsystem(path: Path) -> None:
    for line, module in _imports(path):
        where = f"{path.name}:{line} imports {module}"
        assert not any(_within(module, f"platoonlab.{s}") for s in SUBSYSTEMS), where
        if _within(module, "platoonlab"):
            assert any(_within(module, allowed) for allowed in ALLOWED), where


def test_importing_the_config_loads_no_subsystem() -> None:
    code = (
        "import sys, platoonlab.config\n"
        "print('\\n'.join(m for m in sys.modules if m.startswith('platoonlab.')))\n"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        timeout=300,
        env={"PYTHONPATH": str(SRC), "PATH": ""},
    )
    loaded = proc.stdout.split()
    assert "platoonlab.config.loading" in loaded
    bad = [m for m in loaded if any(_within(m, f"platoonlab.{s}") for s in SUBSYSTEMS)]
    assert not bad


def test_no_module_imports_a_private_name_of_the_config() -> None:
    offenders = []
    for path in sorted((SRC / "platoonlab").rglob("*.py")):
        if PACKAGE in path.parents:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and _within(node.module or "", "platoonlab.config"):
                private = [a.name for a in node.names if a.name.startswith("_")]
                if private or "._" in (node.module or ""):
                    offenders.append(f"{path.relative_to(SRC)}:{node.lineno} {private}")
    assert not offenders
