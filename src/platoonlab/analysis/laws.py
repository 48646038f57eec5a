"""Which law the analysis sees: each follower's linearisation, offered by its controller.

The exact analysis covers every controller whose class offers ``linearize`` (see
:mod:`platoonlab.control.linearization`); the paper's closed forms (Theorem 1/2, h_min,
``H_l``) only the paper's linear law, :class:`~platoonlab.control.linear.LinearController`.
"""

from __future__ import annotations

from platoonlab.config import Config
from platoonlab.control.linear import LinearController
from platoonlab.control.linearization import Linearization
from platoonlab.errors import AnalysisError


def paper_law(config: Config) -> bool:
    """True when the followers run the paper's linear law (the closed forms apply)."""
    return config.controller_cls is LinearController


def require_linearization(config: Config) -> None:
    """Raise :class:`AnalysisError` unless the controller offers its linearisation."""
    if not callable(getattr(config.controller_cls, "linearize", None)):
        raise AnalysisError(
            f"controller.kind: controller {config.controller.kind!r} offers no linearisation"
            " (its class has no linearize(gains, vehicle, config)), so it cannot be analysed;"
            " simulate it instead"
        )


def linearization(config: Config, i: int) -> Linearization:
    """Follower ``i``'s law, linearised by its controller and checked against the view."""
    require_linearization(config)
    veh = config.vehicles[i]
    where = f"controller.kind: {config.controller.kind!r}.linearize (vehicle {i})"
    try:
        lin = config.controller_cls.linearize(veh.gains, veh, config)
    except (ValueError, TypeError, ArithmeticError) as exc:
        raise AnalysisError(f"{where} failed: {exc}") from None
    if not isinstance(lin, Linearization):
        raise AnalysisError(f"{where} must return a Linearization, got {type(lin).__name__}")
    seen = {i, *config.topology.neighbors[i]}
    unseen = sorted(lin.vehicles() - seen)
    if unseen:
        raise AnalysisError(
            f"{where}: reads vehicles {unseen}, which are not its neighbours"
            f" {sorted(config.topology.neighbors[i])}"
        )
    return lin
