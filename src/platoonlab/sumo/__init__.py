"""SUMO co-simulation and cross-validation against Plexe's controllers (extra ``[sumo]``).

``simulate(config, options) -> SimulationResult`` runs the platoon in SUMO with our
controllers (:mod:`platoonlab.sumo.engine`); ``cross_validate`` compares our laws with
Plexe's inside SUMO and with the native engine (:mod:`platoonlab.sumo.crossval`).
Importing this package without the extra raises one
:class:`~platoonlab.errors.SimulationError` line.
"""

from __future__ import annotations

from platoonlab.sumo.backend import available, libsumo

libsumo()  # fail at import, with one clear line, when the extra is missing

from platoonlab.sumo.drivers import DRIVERS  # noqa: E402
from platoonlab.sumo.engine import SumoOptions, simulate  # noqa: E402
from platoonlab.sumo.options import sumo_options  # noqa: E402
from platoonlab.sumo.traffic import CutIn, HumanTraffic, Traffic  # noqa: E402

__all__ = [
    "DRIVERS",
    "CutIn",
    "HumanTraffic",
    "SumoOptions",
    "Traffic",
    "available",
    "simulate",
    "sumo_options",
]
