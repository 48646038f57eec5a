"""Stability analysis: the paper's sufficient conditions next to exact verdicts.

``analyze(config) -> AnalysisReport``; the parts are usable on their own:
:mod:`~platoonlab.analysis.conditions` (Theorem 1/2, h_min),
:mod:`~platoonlab.analysis.frequency` (exact H_l(jω), vectorised H∞),
:mod:`~platoonlab.analysis.margins` (exact delay margin of the scalar loop, vectorised),
:mod:`~platoonlab.analysis.interconnection` (any topology, heterogeneous, whole platoon),
:mod:`~platoonlab.analysis.platoon_stability` (exact internal stability of the whole loop),
:mod:`~platoonlab.analysis.assess` (``analyze``), :mod:`~platoonlab.analysis.report`.
"""

from __future__ import annotations

from platoonlab.analysis.assess import analyze
from platoonlab.analysis.conditions import Condition, h_min
from platoonlab.analysis.frequency import h_l, hinf_h_l
from platoonlab.analysis.interconnection import (
    FrequencyResponse,
    Interconnection,
    build,
    coupling,
    frequency_response,
)
from platoonlab.analysis.margins import LoopStability, loop_stability
from platoonlab.analysis.platoon_stability import PlatoonStability, stability
from platoonlab.analysis.report import AnalysisReport, HinfEntry, VehicleReport

__all__ = [
    "AnalysisReport",
    "Condition",
    "FrequencyResponse",
    "HinfEntry",
    "Interconnection",
    "LoopStability",
    "PlatoonStability",
    "VehicleReport",
    "analyze",
    "build",
    "coupling",
    "frequency_response",
    "h_l",
    "h_min",
    "hinf_h_l",
    "loop_stability",
    "stability",
]
