"""platoonlab: design, prove, simulate, run and compare CACC vehicle platoons."""

from __future__ import annotations

from platoonlab.errors import ConfigError, InputError, PlatoonlabError

__version__ = "0.1.0"

# Not typing.TYPE_CHECKING: importing typing would delay the CLI's Ctrl-C handling at start.
TYPE_CHECKING = False
if TYPE_CHECKING:
    from platoonlab.analysis import AnalysisReport, analyze
    from platoonlab.config import Config, load_config, loads, parse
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

_LAZY = {
    "Config": "platoonlab.config",
    "load_config": "platoonlab.config",
    "loads": "platoonlab.config",
    "parse": "platoonlab.config",
    "analyze": "platoonlab.analysis",
    "AnalysisReport": "platoonlab.analysis",
    "simulate": "platoonlab.sim",
    "SimulationResult": "platoonlab.sim",
}
"""Public name -> module that defines it."""


def __getattr__(name: str) -> object:
    # Everything heavy (pydantic, scipy, numba: the config already loads the controllers'
    # compiled laws) loads on first use, so that `import platoonlab` is instant and
    # `python -m platoonlab` installs its Ctrl-C handling before any of it runs.
    try:
        module_name = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module 'platoonlab' has no attribute {name!r}") from None
    import importlib

    return getattr(importlib.import_module(module_name), name)
