"""Controllers behind one interface, chosen by ``controller.kind`` from a registry."""

from platoonlab.control.acc import AccController
from platoonlab.control.linear import LinearController
from platoonlab.control.linearization import Linearization
from platoonlab.control.ploeg import PloegController
from platoonlab.control.registry import known, lookup, register

__all__ = [
    "AccController",
    "LinearController",
    "Linearization",
    "PloegController",
    "known",
    "lookup",
    "register",
]
