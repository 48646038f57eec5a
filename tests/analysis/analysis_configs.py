"""Configs for the analysis tests, built in code (the same schema as the TOML files)."""

from __future__ import annotations

from typing import Any

from platoonlab.config import Config, parse


def make_config(
    *,
    n: int,
    topology: str = "mpf",
    r: int | None = None,
    tau: float = 0.9,
    kp: float = 0.1,
    kv: float = 0.61,
    ka: float = 0.41,
    h: float = 0.78,
    delay: float = 0.05,
    own: bool = True,
    vehicles: tuple[dict[str, Any], ...] = (),
) -> Config:
    platoon: dict[str, Any] = {"vehicles": n, "topology": topology}
    if r is not None:
        platoon["predecessors"] = r
    return parse(
        {
            "platoon": platoon,
            "vehicle": {"tau": tau},
            "spacing": {"headway": h, "standstill": 0.6},
            "controller": {"kind": "linear", "kp": kp, "kv": kv, "ka": ka, "delay_own_state": own},
            "comms": {"delay": delay},
            "sim": {"duration": 10.0, "dt": 0.01},
            "vehicles": list(vehicles),
        }
    )
