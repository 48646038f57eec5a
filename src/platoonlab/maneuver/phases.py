"""A time-varying topology analysed piecewise: the verdicts of each maneuver phase.

A phase's platoon is the sub-platoon of its present slots (:class:`~platoonlab.maneuver.plan.
Phase`): a config of those vehicles, re-indexed in slot order, with the phase's neighbour
sets as an ``explicit`` topology, each vehicle's parameters and per-link channel overrides
kept. :func:`phase_reports` analyses each with :func:`platoonlab.analysis.analyze` (the
exact internal and string stability at the configured Δ, h_min, the paper's conditions),
so ``analyze`` and ``simulate`` can report the verdicts the platoon has in every phase.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from platoonlab.analysis import AnalysisReport, analyze
from platoonlab.analysis.criteria import DEFAULT, StringCriterion
from platoonlab.config import Config
from platoonlab.config.loading import parse
from platoonlab.maneuver.plan import Phase, build_plan


def sub_config(config: Config, phase: Phase) -> Config:
    """The config of ``phase``'s sub-platoon (see the module docstring)."""
    index = {s: k for k, s in enumerate(phase.present)}
    data = config.to_dict()
    data.pop("maneuvers", None)
    data["platoon"] = {
        "vehicles": len(phase.present),
        "topology": "explicit",
        "neighbors": {
            str(index[s]): [index[j] for j in phase.neighbors[s]] for s in phase.present[1:]
        },
    }
    data["vehicles"] = [
        {**ov, "index": index[ov["index"]]}
        for ov in data.get("vehicles", [])
        if ov["index"] in index
    ]
    comms = data.get("comms", {})
    kept = []
    for link in comms.get("links", []):
        a, b = link.get("from"), link.get("to")
        if (
            a in index
            and b in index
            and index[a] in data["platoon"]["neighbors"].get(str(index[b]), [])
        ):
            kept.append({**link, "from": index[a], "to": index[b]})
    if "links" in comms:
        comms["links"] = kept
    sim = data.get("sim", {})
    sim.pop("initial", None)
    return parse(data, source=config.source)


@dataclass(frozen=True)
class PhaseReport:
    """One phase and its sub-platoon's analysis (None: no follower to analyse)."""

    phase: Phase
    report: AnalysisReport | None

    def to_dict(self) -> dict[str, Any]:
        """The ``maneuvers`` block entry of ``analyze --json``."""
        ph, rep = self.phase, self.report
        out: dict[str, Any] = {
            "phase": ph.name,
            "present": list(ph.present),
            "neighbors": {str(s): list(ph.neighbors[s]) for s in ph.present[1:]},
        }
        if rep is None:
            return out | {"note": "only the leader is present: nothing to analyse"}
        return out | {
            "internally_stable": rep.internally_stable,
            "string_stable": rep.string_stable,
            "string_criterion": rep.criterion.value,
            "string_stable_chosen": rep.chosen.holds,
            "string_criteria": {c.value: v.holds for c, v in rep.criteria.items()},
            "h_min": rep.h_min,
            "delay_margin": None if rep.delay_margin == float("inf") else rep.delay_margin,
            "sufficient_conditions_hold": rep.sufficient_conditions_hold,
            "paper_specification_holds": rep.specification_holds,
        }

    def line(self) -> str:
        """One line: the phase, its slots and its verdicts."""
        ph, rep = self.phase, self.report
        head = f"{ph.name}: slots {list(ph.present)}"
        if rep is None:
            return head + ", only the leader"
        h_min = "-" if rep.h_min is None else f"{rep.h_min:.3f} s"
        return (
            f"{head}: internally {'stable' if rep.internally_stable else 'UNSTABLE'},"
            f" string {'stable' if rep.chosen.holds else 'NOT stable'}"
            f" ({rep.criterion.value}), h_min {h_min}"
        )


def phase_reports(config: Config, criterion: StringCriterion = DEFAULT) -> list[PhaseReport]:
    """The analysis of every phase of ``config``'s maneuvers, in order."""
    out = []
    for phase in build_plan(config).phases:
        if len(phase.present) < 2:
            out.append(PhaseReport(phase, None))
            continue
        out.append(PhaseReport(phase, analyze(sub_config(config, phase), criterion)))
    return out
