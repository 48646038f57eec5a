"""Maneuver configs for the tests: the paper's platoon (examples/paper_tpf.toml) cruising."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from platoonlab.config import Config
from platoonlab.config.loading import parse
from platoonlab.config.model import set_path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_tpf.toml"


def maneuver_config(
    maneuvers: list[dict[str, Any]],
    updates: dict[str, Any] | None = None,
    *,
    vehicles: int = 4,
    speed: float = 10.0,
) -> Config:
    """The paper's platoon of ``vehicles`` at ``speed`` [m/s] with a constant-speed leader
    and ``maneuvers``; ``updates`` dotted paths on top."""
    data = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    data["platoon"]["vehicles"] = vehicles
    data["leader"] = {"segments": []}
    data["sim"]["initial"] = {"speeds": [speed] * vehicles}
    data["maneuvers"] = maneuvers
    for path, value in (updates or {}).items():
        set_path(data, path, value)
    return parse(data, source=PAPER)
