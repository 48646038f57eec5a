"""Configs of the sampled-analysis tests: the paper's platform (examples/paper_tpf_platform.toml,
table two_pf_parameters' gains on a 10 Hz controller, 50 Hz low level, 10 Hz beacons) made
linear: no limits, no noise, no loss, no jitter, no timeout, cruising so nothing stops."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from platoonlab.config import Config, parse, set_path

ROOT = Path(__file__).resolve().parents[2]
PLATFORM = ROOT / "examples" / "paper_tpf_platform.toml"
CRUISE = 10.0  # [m/s]


def platform(
    updates: dict[str, Any] | None = None,
    segments: list[dict[str, Any]] | None = None,
    topology: str | None = None,
) -> Config:
    """The paper's platform with the nonlinear and random parts removed, then ``updates``
    (``topology``: another named topology than the paper's MPF with r = 2)."""
    data = tomllib.loads(PLATFORM.read_text(encoding="utf-8"))
    vehicles = data["platoon"]["vehicles"]
    data["vehicle"].pop("accel_limits", None)
    data["vehicle"].pop("max_speed", None)
    data["vehicle"]["allow_reverse"] = True
    data.pop("sensors", None)
    for key in ("loss", "jitter", "timeout"):
        data["comms"].pop(key, None)
    data["sim"]["initial"] = {"speeds": [CRUISE] * vehicles}
    if topology is not None:
        data["platoon"]["topology"] = topology
        data["platoon"].pop("predecessors", None)
    if segments is not None:
        data["leader"] = {"segments": segments}
    for path, value in (updates or {}).items():
        set_path(data, path, value)
    return parse(data, source=PLATFORM)
