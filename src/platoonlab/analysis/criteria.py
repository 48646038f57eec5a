"""Which string stability: the exact criteria, named, each computed from an AnalysisReport.

The same words "string stable" cover several criteria in the literature, and they disagree
on the paper's own platoon (vehicle 1's ``||P_1/P_0||∞ = 1.08`` while every spacing-error
ratio is below 1). Every verdict names the one it uses:

``error``
    ``||E_i/E_{i-1}||∞ <= 1`` for every follower i >= 2 (spacing errors do not amplify along
    the string); ``analyze``'s ``string_stable`` since the start.
``position``
    ``||P_i/P_{i-1}||∞ <= 1`` for every follower i >= 1, vehicle 1 included: the ℒ2 output
    criterion of Ploeg, van de Wouw and Nijmeijer, "Lp string stability of cascaded systems",
    IEEE TCST 22(2), 2014 (positions, speeds and accelerations share the ratio).
``paper``
    ``||H_l||∞ <= 1/r_i`` for every l and every predecessor-following vehicle, exact norms
    (eq. ``string_stability_specification``); not applicable to other vehicles.
``all``
    every one of them (``paper`` counted where it applies).

Each also requires exact internal stability of the whole platoon: a ratio of unstable
responses has no H∞ norm. The *margin* of a criterion is relative, ``1 - norm / bound``
minimised over the ratios it covers (>= 0 when it holds; ``-inf`` when internally
unstable), so the criteria's margins compare on one scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import TYPE_CHECKING, Any

from platoonlab.errors import ConfigError

if TYPE_CHECKING:
    from platoonlab.analysis.report import AnalysisReport

STRING_TOL = 1e-9  # relative slack of a norm against its bound, as in report.py [-]


class StringCriterion(StrEnum):
    """The string-stability criterion behind a verdict."""

    ERROR = "error"
    POSITION = "position"
    PAPER = "paper"
    ALL = "all"


DEFINITIONS: dict[StringCriterion, str] = {
    StringCriterion.ERROR: "||E_i/E_(i-1)||∞ <= 1 for every follower i >= 2 (spacing errors)",
    StringCriterion.POSITION: "||P_i/P_(i-1)||∞ <= 1 for every follower i >= 1, vehicle 1"
    " included (Ploeg et al. 2014, ℒ2 output string stability)",
    StringCriterion.PAPER: "||H_l||∞ <= 1/r_i for every l, every MPF vehicle, exact norms"
    " (eq. string_stability_specification)",
    StringCriterion.ALL: "error, position and paper together",
}

DEFAULT = StringCriterion.ERROR
"""``analyze``'s default: the verdict ``string_stable`` and ``--strict`` always used."""


def parse_criterion(text: str, option: str = "--criterion") -> StringCriterion:
    """``"position"`` -> :attr:`StringCriterion.POSITION`; a one-line error otherwise."""
    try:
        return StringCriterion(text.strip().lower())
    except ValueError:
        known = ", ".join(c.value for c in StringCriterion)
        raise ConfigError(f"{option}: unknown criterion {text!r} (known: {known})") from None


@dataclass(frozen=True)
class CriterionVerdict:
    """One criterion on one report: does it hold, by how much, and where it is tightest."""

    criterion: StringCriterion
    holds: bool | None  # None: the criterion applies to no vehicle
    margin: float | None  # min over the ratios of 1 - norm/bound; -inf if unstable
    worst: str  # the tightest ratio, e.g. "P1/P0 = 1.0796 at 0.22 rad/s"

    @property
    def definition(self) -> str:
        return DEFINITIONS[self.criterion]

    def to_dict(self) -> dict[str, Any]:
        m = self.margin
        return {
            "criterion": self.criterion.value,
            "definition": self.definition,
            "holds": self.holds,
            "margin": None if m is None or not math.isfinite(m) else m,
            "worst": self.worst,
        }


def _omega(w: float) -> str:
    return "ω -> inf" if math.isinf(w) else ("ω -> 0" if w == 0 else f"{w:.3g} rad/s")


def _from_ratios(
    crit: StringCriterion, stable: bool, items: list[tuple[str, float, float, float]]
) -> CriterionVerdict:
    """``items``: (name, norm, bound, omega) of every ratio the criterion covers."""
    if not items:
        return CriterionVerdict(crit, None, None, "applies to no vehicle")
    rel = [(1.0 - norm / bound, name, norm, w) for name, norm, bound, w in items]
    margin, name, norm, w = min(rel, key=lambda x: x[0])
    worst = f"{name} = {norm:.4f} at {_omega(w)}"
    holds = stable and margin >= -STRING_TOL
    if not stable:
        return CriterionVerdict(crit, False, -math.inf, "not internally stable; " + worst)
    return CriterionVerdict(crit, holds, margin, worst)


def verdict(report: AnalysisReport, criterion: StringCriterion) -> CriterionVerdict:
    """The verdict of ``criterion`` on ``report`` (exact norms already in the report)."""
    stable = report.internally_stable
    if criterion is StringCriterion.ERROR:
        items = [
            (v.spacing_ratio.name, v.spacing_ratio.norm, 1.0, v.spacing_ratio.omega)
            for v in report.vehicles
            if v.spacing_ratio is not None
        ]
        if not items:  # one follower: nothing can amplify, internal stability decides
            return CriterionVerdict(
                criterion, stable, math.inf if stable else -math.inf, "no follower i >= 2"
            )
        return _from_ratios(criterion, stable, items)
    if criterion is StringCriterion.POSITION:
        items = [
            (v.position_ratio.name, v.position_ratio.norm, 1.0, v.position_ratio.omega)
            for v in report.vehicles
        ]
        return _from_ratios(criterion, stable, items)
    if criterion is StringCriterion.PAPER:
        items = [
            (f"veh {v.index} H_{e.l}", e.norm, e.bound, e.omega)
            for v in report.vehicles
            if v.mpf
            for e in v.hinf
        ]
        out = _from_ratios(criterion, stable, items)
        if out.holds and report.specification_holds is False:  # a vehicle's own loop
            return CriterionVerdict(criterion, False, out.margin, out.worst)
        return out
    parts = [verdict(report, c) for c in (StringCriterion.ERROR, StringCriterion.POSITION)]
    paper = verdict(report, StringCriterion.PAPER)
    if paper.holds is not None:
        parts.append(paper)
    tight = min(parts, key=lambda p: -math.inf if p.margin is None else p.margin)
    return CriterionVerdict(
        criterion,
        all(bool(p.holds) for p in parts),
        tight.margin,
        f"{tight.criterion.value}: {tight.worst}",
    )


def verdicts(report: AnalysisReport) -> dict[StringCriterion, CriterionVerdict]:
    """Every criterion's verdict on ``report``, in :class:`StringCriterion` order."""
    return {c: verdict(report, c) for c in StringCriterion}
