"""Under CI=true the optional Foxglove extra must be installed: its module-level
``importorskip`` in test_foxglove.py would otherwise skip silently (the SUMO tests have the
same rule in tests/sumo/conftest.py)."""

from __future__ import annotations

import importlib.util
import os

import pytest


@pytest.mark.skipif(os.environ.get("CI") != "true", reason="the rule holds under CI=true only")
def test_ci_has_the_foxglove_extra() -> None:
    assert importlib.util.find_spec("foxglove") is not None, (
        "CI=true requires the foxglove extra (pip install '.[foxglove]')"
    )
