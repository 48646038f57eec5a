"""Library code builds figures on ``matplotlib.figure.Figure`` (object-oriented API): no
module of the package imports pyplot or switches the global backend, so using platoonlab
never touches a user's pyplot state (open figures, the backend of their notebook)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "platoonlab"


def _violations(source: str) -> list[str]:
    """``pyplot`` imports and ``matplotlib.use(...)`` calls in ``source``, as text."""
    found = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found += [f"import {a.name}" for a in node.names if "pyplot" in a.name]
        elif isinstance(node, ast.ImportFrom):
            module = node.module or ""
            names = [a.name for a in node.names]
            if "pyplot" in module or (module == "matplotlib" and "pyplot" in names):
                found.append(f"from {module} import {', '.join(names)}")
        elif (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute)
            and node.func.attr == "use"
            and isinstance(node.func.value, ast.Name)
            and node.func.value.id == "matplotlib"
        ):
            found.append("matplotlib.use(...)")
    return found


@pytest.mark.parametrize(
    ("source", "expected"),
    [
        ("import matplotlib.pyplot as plt", ["import matplotlib.pyplot"]),
        ("from matplotlib import pyplot", ["from matplotlib import pyplot"]),
        ("from matplotlib.pyplot import subplots", ["from matplotlib.pyplot import subplots"]),
        ("def f():\n    import matplotlib\n    matplotlib.use('Agg')", ["matplotlib.use(...)"]),
        ("from matplotlib.figure import Figure", []),
    ],
)
def test_the_check_finds_pyplot(source: str, expected: list[str]) -> None:
    assert _violations(source) == expected


def test_no_module_of_the_package_uses_pyplot() -> None:
    modules = sorted(PACKAGE.rglob("*.py"))
    assert len(modules) > 50  # the package's tree, not an empty folder
    bad = {
        str(p.relative_to(PACKAGE)): v
        for p in modules
        if (v := _violations(p.read_text(encoding="utf-8")))
    }
    assert bad == {}
