"""SUMO is an optional extra: its tests skip without it, except in CI where they must fail.

Every module here imports :mod:`platoonlab.sumo`, which raises when the extra is missing,
so without SUMO each module is collected as a single item that skips with the reason (or,
with ``CI=true``, fails) instead of erroring at import.
"""

from __future__ import annotations

import importlib.util
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

MISSING = "SUMO is not installed: pip install 'platoonlab[sumo]'"


def installed() -> bool:
    """Are ``libsumo`` and ``eclipse-sumo`` importable (without importing them)?"""
    return all(importlib.util.find_spec(name) is not None for name in ("libsumo", "sumo"))


def require_sumo() -> None:
    """Skip (or, with CI=true, fail) when the ``[sumo]`` extra is not installed."""
    if installed():
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true requires the SUMO extra; {MISSING}")
    pytest.skip(MISSING)


class _NeedsSumo(pytest.Item):
    def runtest(self) -> None:
        require_sumo()

    def reportinfo(self) -> tuple[Path, int, str]:
        return self.path, 0, f"{self.path.name}: needs SUMO"


class _ModuleWithoutSumo(pytest.File):
    def collect(self) -> Iterator[pytest.Item]:
        yield _NeedsSumo.from_parent(self, name="needs_sumo")


def pytest_pycollect_makemodule(module_path: Path, parent: Any) -> Any:
    if installed():
        return None  # the usual collection
    return _ModuleWithoutSumo.from_parent(parent, path=module_path)
