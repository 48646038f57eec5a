"""SUMO is an optional extra: its tests skip without it, except in CI where they must run."""

from __future__ import annotations

import os

import pytest

from platoonlab.sumo.backend import MISSING, available


def require_sumo() -> None:
    """Skip (or, with CI=true, fail) when the ``[sumo]`` extra is not installed."""
    if available():
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true requires the SUMO extra; {MISSING}")
    pytest.skip(MISSING)


@pytest.fixture
def sumo() -> None:
    """Use in tests that run SUMO (``pytestmark = pytest.mark.usefixtures("sumo")``)."""
    require_sumo()
