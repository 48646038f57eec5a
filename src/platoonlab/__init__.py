"""platoonlab: design, prove, simulate, run and compare CACC vehicle platoons."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.config import Config, load_config, loads, parse
from platoonlab.errors import ConfigError, InputError, PlatoonlabError

__version__ = "0.1.0"

if TYPE_CHECKING:
    from platoonlab.analysis import AnalysisReport, analyze
    from platoonlab.sim import SimulationResult, simulate

__all__ = [
    "AnalysisReport",
    "Config",
    "ConfigError",
    "InputError",
    "PlatoonlabError",
    "SimulationResult",
    "analyze",
    "load_config",
    "loads",
    "parse",
    "simulate",
]


def __getattr__(name: str) -> Any:
    # Heavy parts (scipy, numba) load on first use so that `import platoonlab` stays fast.
    if name in ("analyze", "AnalysisReport"):
        from platoonlab import analysis

        return getattr(analysis, name)
    if name in ("simulate", "SimulationResult"):
        from platoonlab import sim

        return getattr(sim, name)
    raise AttributeError(f"module 'platoonlab' has no attribute {name!r}")
