"""Configs for the simulation tests: the paper's platoon (table two_pf_parameters) with
dotted-path changes, and a probe controller that exposes what a law sees."""

# The probe shares the law and pack() signature without reading all of it.
# ruff: noqa: ARG003

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from numba import njit
from pydantic import BaseModel, ConfigDict

from platoonlab.config import Config, parse, set_path

ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "examples" / "paper_tpf.toml"


def paper_data() -> dict[str, Any]:
    return tomllib.loads(PAPER.read_text(encoding="utf-8"))


def make(
    updates: dict[str, Any] | None = None,
    *,
    segments: list[dict[str, Any]] | None = None,
    source: Path | None = None,
) -> Config:
    """The paper's config with ``updates`` (dotted paths) and optionally other segments."""
    data = paper_data()
    if segments is not None:
        data["leader"] = {"segments": segments}
    for path, value in (updates or {}).items():
        set_path(data, path, value)
    return parse(data, source=source or PAPER)


class NoGains(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


@njit(cache=True)
def probe_law(
    i: int,
    nbrs: Any,
    p: Any,
    v: Any,
    a: Any,
    u: Any,
    known: Any,
    gap: float,
    gap_rate: float,
    headway: Any,
    standstill: Any,
    length: Any,
    params: Any,
    mem: Any,
    dt: float,
) -> float:
    """Commands the speed it holds for neighbour ``params[0]`` (or NaN when unknown), so the
    recorded u_i shows exactly what the channel delivered."""
    j = int(params[0])
    return float(v[j]) if known[j] else np.nan


class Probe:
    kind: ClassVar[str] = "probe"
    Params: ClassVar[type[NoGains]] = NoGains
    memory: ClassVar[int] = 0
    law: ClassVar[Any] = probe_law

    @classmethod
    def pack(cls, gains: BaseModel, vehicle: Any, config: Any) -> Any:
        return np.array([max(vehicle.index - 1, 0)], dtype=np.float64)


def with_probe(config: Config) -> Config:
    """``config`` with every follower running :class:`Probe`."""
    return dataclasses.replace(config, controller_cls=Probe)
