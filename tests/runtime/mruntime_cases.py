"""Small maneuver configs for the platform's tests: the paper's platoon (examples/paper_tpf.toml,
table two_pf_parameters: tau 0.9 s, h 0.78 s, d 0.6 m, length 0) cruising at constant speed,
short enough for a launched run of at most 40 s of platform time."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

from platoonlab.config import Config
from platoonlab.config.loading import parse

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_tpf.toml"
SPEED = 5.0  # [m/s]
DURATION = 40.0  # [s] platform time of a launched run
SCALE = 2.0  # platform time runs this much faster than the wall clock

TOLERANCE = 0.5  # [m] in position / gap open and closed (the paper's gains settle slowly)
RATE = 2.0  # [m/s] gap open/close rate
JOIN_TAIL = {"kind": "join", "vehicle": 3, "start": 2.0, "rate": RATE, "behind": 4.0,
             "tolerance": TOLERANCE}  # fmt: skip
JOIN_MIDDLE = {**JOIN_TAIL, "vehicle": 2}
LEAVE_MIDDLE = {"kind": "leave", "vehicle": 2, "start": 2.0, "rate": RATE,
                "tolerance": TOLERANCE}  # fmt: skip
CUT_IN = {"kind": "cut_in", "vehicle": 2, "start": 3.0, "rate": RATE, "length": 1.0,
          "stay": 4.0, "tolerance": TOLERANCE}  # fmt: skip


def document(
    maneuvers: list[dict[str, Any]], *, runtime: bool = True, safety: bool = True
) -> dict[str, Any]:
    """The config document: 4 vehicles at :data:`SPEED`, a constant-speed leader, the
    controller and the beacons at 10 Hz, and ``maneuvers`` (``safety``: the supervisor as
    the runtime's default, on; else off)."""
    data = tomllib.loads(PAPER.read_text(encoding="utf-8"))
    data["leader"] = {"segments": []}
    data["sim"]["duration"] = DURATION
    data["sim"]["initial"] = {"speeds": [SPEED] * data["platoon"]["vehicles"]}
    data["controller"]["rate"] = 10.0
    data["comms"]["rate"] = 10.0
    data["maneuvers"] = maneuvers
    if not safety:
        data["safety"] = {"enabled": False}
    if runtime:
        data["runtime"] = {"time_scale": SCALE, "platoon_id": "mplatoon"}
    return data


def config(maneuvers: list[dict[str, Any]], *, safety: bool = True) -> Config:
    """The parsed :func:`document`."""
    return parse(document(maneuvers, safety=safety), source=PAPER)


def write(tmp: Path, maneuvers: list[dict[str, Any]], name: str = "m.toml") -> Path:
    """:func:`document` written as TOML into ``tmp`` (its custom files, none here, resolve
    against ``tmp``)."""
    path = tmp / name
    path.write_text(dumps(document(maneuvers)), encoding="utf-8")
    return path


def _value(x: Any) -> str:
    if isinstance(x, bool):
        return "true" if x else "false"
    if isinstance(x, str):
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(x, list):
        return "[" + ", ".join(_value(v) for v in x) + "]"
    if isinstance(x, dict):
        return "{" + ", ".join(f"{k} = {_value(v)}" for k, v in x.items()) + "}"
    return repr(x)


def dumps(data: dict[str, Any], prefix: str = "") -> str:
    """TOML text of a config document (tables, arrays of tables, scalars, arrays)."""
    lines: list[str] = []
    rows: list[str] = []
    tables = []
    for key, value in data.items():
        if isinstance(value, dict):
            tables.append((key, value))
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            for row in value:  # after the scalars, so that none lands in a row
                rows.append(f"[[{prefix}{key}]]")
                rows += [f"{k} = {_value(v)}" for k, v in row.items()]
        elif not (isinstance(value, list) and not value and key == "segments"):
            lines.append(f"{key} = {_value(value)}")
    text = "\n".join(lines + rows) + "\n"
    for key, value in tables:
        inner = dumps(value, f"{prefix}{key}.")
        head = f"[{prefix}{key}]\n"
        text += "\n" + head + inner
    return text
