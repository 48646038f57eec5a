"""What ``platoonlab design`` is asked: unknowns, bounds, robust ranges, objective, criterion.

Parsed once at the boundary (``--bound kp=0.01:2``, ``--robust vehicle.tau=0.7:1.1``) into a
frozen :class:`DesignProblem`; :mod:`platoonlab.analysis.design` solves it.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from enum import StrEnum
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np

from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.mpf_batch import FloatArray
from platoonlab.config import Config
from platoonlab.errors import ConfigError

if TYPE_CHECKING:
    from platoonlab.analysis.design_spacing import SpacingLimit

GAINS = ("kp", "kv", "ka")
UNKNOWNS = (*GAINS, "h")
PATHS = {"kp": "controller.kp", "kv": "controller.kv", "ka": "controller.ka"}
PATHS["h"] = "spacing.headway"
_ALIASES = {v: k for k, v in PATHS.items()} | {"headway": "h"}

DEFAULT_BOUNDS: dict[str, tuple[float, float]] = {
    "kp": (0.01, 2.0),  # [1/s^2]
    "kv": (0.01, 3.0),  # [1/s]
    "ka": (0.0, 2.0),  # [-]
    "h": (0.05, 5.0),  # [s]
}
"""Search box when no ``--bound`` narrows it; the paper's gains (0.1, 0.61, 0.41) lie inside."""

ROBUST: dict[str, str] = {
    "vehicle.tau": "tau",
    "tau": "tau",
    "comms.delay": "delay",
    "delay": "delay",
    "platoon.vehicles": "vehicles",
    "vehicles": "vehicles",
}
"""``--robust`` paths -> the uncertain parameter."""


class GainMode(StrEnum):
    """``shared``: one (kp, kv, ka) for every follower; ``per-vehicle``: one per follower;
    ``auto``: shared, and per-vehicle when no shared design exists."""

    SHARED = "shared"
    PER_VEHICLE = "per-vehicle"
    AUTO = "auto"


class Objective(StrEnum):
    """``headway``: the shortest feasible h; ``margin``: the best margins at the config's h."""

    HEADWAY = "headway"
    MARGIN = "margin"


@dataclass(frozen=True)
class Weights:
    """The ``margin`` objective ``J = string m_s + delay m_d - peak (||P_{N-1}/P_0||∞ - 1)``.

    ``m_s`` is the criterion's relative margin (:mod:`platoonlab.analysis.criteria`),
    ``m_d = 1 - Δ_max/Δ*`` the relative delay headroom (Δ* the exact delay margin, Δ_max the
    largest delay considered; 1 when Δ* is infinite), each the worst over the robust ranges.
    """

    string: float = 1.0
    delay: float = 1.0
    peak: float = 1.0


@dataclass(frozen=True)
class Range:
    """An uncertain parameter and its closed interval."""

    name: str  # "tau", "delay" or "vehicles"
    lo: float
    hi: float


_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_INTERVAL = re.compile(rf"^(?P<key>[\w.]+)=(?P<lo>{_NUM}):(?P<hi>{_NUM})$")


def _interval(text: str, option: str) -> tuple[str, float, float]:
    m = _INTERVAL.match(text.strip())
    if m is None:
        raise ConfigError(f"{option}: expected NAME=LO:HI, got {text!r}")
    lo, hi = float(m["lo"]), float(m["hi"])
    if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
        raise ConfigError(f"{option}: need finite LO <= HI, got {text!r}")
    return m["key"], lo, hi


def parse_bound(text: str) -> tuple[str, float, float]:
    """``kp=0.01:2`` (also ``controller.kp``, ``h``, ``spacing.headway``) -> (name, lo, hi)."""
    key, lo, hi = _interval(text, "--bound")
    name = _ALIASES.get(key, key)
    if name not in UNKNOWNS:
        raise ConfigError(f"--bound: cannot bound {key!r} (known: {', '.join(UNKNOWNS)})")
    if name == "kp" and lo <= 0:
        raise ConfigError(f"--bound: kp must be > 0 on the whole interval, got {text!r}")
    if name != "kp" and lo < 0:
        raise ConfigError(f"--bound: {name} must be >= 0 on the whole interval, got {text!r}")
    if name == "h" and hi <= 0:
        raise ConfigError(f"--bound: h must be > 0, got {text!r}")
    return name, lo, hi


def parse_robust(text: str) -> Range:
    """``vehicle.tau=0.7:1.1``, ``comms.delay=0:0.15`` or ``platoon.vehicles=2:10``."""
    key, lo, hi = _interval(text, "--robust")
    if key not in ROBUST:
        known = "vehicle.tau, comms.delay, platoon.vehicles"
        raise ConfigError(f"--robust: cannot vary {key!r} (known: {known})")
    name = ROBUST[key]
    if name == "tau" and lo <= 0:
        raise ConfigError(f"--robust: vehicle.tau must be > 0, got {text!r}")
    if name == "delay" and lo < 0:
        raise ConfigError(f"--robust: comms.delay must be >= 0, got {text!r}")
    if name == "vehicles" and (lo != int(lo) or hi != int(hi) or lo < 2):
        raise ConfigError(f"--robust: platoon.vehicles needs integers >= 2, got {text!r}")
    return Range(name, lo, hi)


@dataclass(frozen=True)
class DesignProblem:
    """A design request on the homogeneous MPF platoon of ``config``."""

    config: Config = field(repr=False)
    criterion: StringCriterion = StringCriterion.ALL
    objective: Objective = Objective.HEADWAY
    bounds: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(DEFAULT_BOUNDS))
    robust: tuple[Range, ...] = ()
    min_delay_margin: float = 0.0  # exact whole-platoon Δ* must reach it [s]
    min_margin: float = 0.0  # criterion's relative margin required, 1 - norm/bound [-]
    weights: Weights = Weights()
    resolution: int = 10  # coarse grid points per gain
    h_tol: float = 2e-3  # headway bisection tolerance [s]
    refine_iterations: int = 80  # Nelder-Mead evaluations per local refinement
    gains: GainMode = GainMode.SHARED  # shared, per follower (front to back), or auto
    max_spacing_error: float | None = None  # simulated |e_i(t)| limit under the leader [m]

    @cached_property
    def spacing(self) -> SpacingLimit | None:
        """The simulated spacing-error constraint (one cache per problem), if requested."""
        if self.max_spacing_error is None:
            return None
        from platoonlab.analysis.design_spacing import SpacingLimit

        return SpacingLimit(self.config, self.max_spacing_error)

    @property
    def per_vehicle(self) -> bool:
        return self.gains is GainMode.PER_VEHICLE

    def range_of(self, name: str) -> Range | None:
        found = [r for r in self.robust if r.name == name]
        return found[-1] if found else None

    @property
    def vehicles(self) -> int:
        """Platoon size the verdicts cover (the largest of the robust range, else the config's;
        a platoon is a prefix of any longer one, so this covers every smaller size)."""
        rng = self.range_of("vehicles")
        return self.config.n if rng is None else max(int(rng.hi), self.config.n)

    def scenario_axis(self, name: str, base: float, num: int) -> FloatArray:
        """Values of ``tau`` or ``delay`` to check: the range on ``num`` points and the config's."""
        rng = self.range_of(name)
        if rng is None:
            return np.array([base])
        vals = np.linspace(rng.lo, rng.hi, num) if rng.hi > rng.lo else np.array([rng.lo])
        return np.unique(np.concatenate([vals, [base]]))
