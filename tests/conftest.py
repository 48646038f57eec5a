"""Shared fixtures: the paper's config and a helper to write variants of it."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "examples" / "paper_tpf.toml"


@pytest.fixture
def paper_path() -> Path:
    """examples/paper_tpf.toml: the paper's table two_pf_parameters."""
    return PAPER


@pytest.fixture
def paper_text() -> str:
    return PAPER.read_text(encoding="utf-8")
