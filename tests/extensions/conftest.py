"""Extension points exercised from outside the package: the toys in ``toys/`` are loaded
the way a user's modules are, by ``"file.py:name"`` references in a config."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "commands"))  # cli_contract


@pytest.fixture
def toys() -> Path:
    """The folder of the toy extension modules."""
    return HERE / "toys"
