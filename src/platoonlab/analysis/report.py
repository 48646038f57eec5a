"""``analyze(config) -> AnalysisReport``: sufficient conditions next to exact verdicts.

Two kinds of answer are reported, and never mixed up:

*sufficient* (the paper, after Abolfazli et al. 2021)
    Theorem 1 (eq. ``internal_stability_conditions``) with its delay bound
    (eq. ``internal_stability_specification``), Theorem 2 (eq.
    ``string_stability_conditions``) and h_min (eq. ``hmin_criteria``), per vehicle with its
    own r_i. When they hold, stability is guaranteed; when they fail, nothing follows.

*exact* (computed here, with the true factor e^{-jωΔ}, no Padé)
    ``internally_stable`` (whole platoon): every root of the platoon's characteristic
    quasi-polynomial ``det M(s)`` lies in the open left half-plane at the configured Δ;
    ``delay_margin``: the largest Δ* with stability for every Δ in [0, Δ*).
    ``string_stable`` (whole platoon) := internally stable AND, for every follower i >= 2,
    ``||E_i/E_{i-1}||∞ <= 1``: spacing errors do not amplify along the string, computed from
    the whole interconnection (:mod:`platoonlab.analysis.interconnection`).
    Alongside, the paper's specification (eq. ``string_stability_specification``,
    ``||H_l||∞ <= 1/r_i`` for every l) is evaluated exactly for each predecessor-following
    vehicle; it is a different, conservative criterion and may disagree with the exact one.

:func:`platoonlab.analysis.assess.analyze` computes the report; this module holds the
result objects and their JSON form.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.analysis import conditions as cond
from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.criteria import DEFAULT, CriterionVerdict, StringCriterion, verdicts
from platoonlab.analysis.frequency import h_l
from platoonlab.analysis.mean_square import MeanSquare
from platoonlab.analysis.params import loop_params
from platoonlab.analysis.peaks import FloatArray
from platoonlab.analysis.platoon_stability import PlatoonStability
from platoonlab.analysis.ratios import RatioNorm
from platoonlab.analysis.robust_delay import RobustDelay
from platoonlab.analysis.sampled import SampledAnalysis
from platoonlab.config import Config

if TYPE_CHECKING:
    from matplotlib.figure import Figure

STRING_TOL = 1e-9  # relative slack when comparing a norm with its bound [-]
HORIZON_EVENTS = 10_000
"""Most crossing delays the listing of stable delay intervals walks through [-]: a crossing
at ω repeats every 2π/ω s, so high gains with a small tau (ω ~ r ka / tau ~ 1e9 rad/s)
would otherwise put billions of them below 3 Δ."""


def _nth_crossing_delay(platoon: PlatoonStability, count: int) -> float:
    """The ``count``-th smallest crossing delay Δ_0 + 2πk/ω over every crossing [s]
    (inf when there are fewer)."""
    if not platoon.crossings:
        return math.inf
    k = np.arange(count, dtype=np.float64)
    delays = np.concatenate([c.delay0 + k * c.period for c in platoon.crossings])
    return float(np.partition(delays, count - 1)[count - 1])


def _finite(x: float) -> float | None:
    """JSON has no infinity: an infinite margin, norm or frequency is written as null."""
    return None if not math.isfinite(x) else x


@dataclass(frozen=True)
class HinfEntry:
    """``||H_l||∞`` of one vehicle (eq. ``transfer_function_H``) against ``1/r_i``."""

    l: int  # noqa: E741 - the paper's index l
    norm: float
    omega: float  # peak frequency [rad/s]; 0 when the sup is the ω -> 0 limit
    bound: float  # 1 / r_i

    @property
    def margin(self) -> float:
        """``bound - norm``; >= 0 when the paper's specification holds for this l."""
        return self.bound - self.norm

    @property
    def holds(self) -> bool:
        return self.norm <= self.bound * (1 + STRING_TOL)

    def to_dict(self) -> dict[str, Any]:
        return {
            "l": self.l,
            "norm": _finite(self.norm),
            "omega": _finite(self.omega),
            "bound": self.bound,
            "margin": _finite(self.margin),
            "holds": self.holds,
        }


@dataclass(frozen=True)
class VehicleReport:
    """Everything about follower ``index``; closed-form parts only for MPF vehicles."""

    index: int
    r: int  # predecessors it listens to, r_i
    neighbors: tuple[int, ...]
    mpf: bool  # listens exactly to i-1..i-r_i: the closed forms apply
    conditions: tuple[cond.Condition, ...]
    h_min: float | None  # eq. hmin_criteria with its own tau, ka and r_i [s]
    sufficient_delay: float | None  # Theorem 1's bound 1/(r_i (kv + kp h)) [s]
    hinf: tuple[HinfEntry, ...]
    internally_stable: bool  # exact, its own loop (neighbours held fixed)
    delay_margin: float  # exact, its own loop [s]
    position_ratio: RatioNorm  # ||P_i/P_{i-1}||∞, whole interconnection
    spacing_ratio: RatioNorm | None  # ||E_i/E_{i-1}||∞ for i >= 2

    @property
    def sufficient_conditions_hold(self) -> bool | None:
        """Theorem 1 (with its delay bound) and Theorem 2; None when they do not apply."""
        if not self.mpf:
            return None
        return all(c.holds for c in self.conditions if c.name.startswith("theorem"))

    @property
    def specification_holds(self) -> bool | None:
        """The paper's ``||H_l||∞ <= 1/r_i`` for every l (exact norms); None if not MPF.

        An internally unstable loop has no H∞ norm (H_l is not in H∞): the specification
        fails whatever the magnitude on the imaginary axis.
        """
        if not self.mpf:
            return None
        return self.internally_stable and all(e.holds for e in self.hinf)

    @property
    def string_stable(self) -> bool | None:
        """``||E_i/E_{i-1}||∞ <= 1`` (exact); None for vehicle 1 (there is no E_0)."""
        return None if self.spacing_ratio is None else self.spacing_ratio.holds

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "r_i": self.r,
            "neighbors": list(self.neighbors),
            "mpf": self.mpf,
            "hinf": [e.to_dict() for e in self.hinf],
            "paper_specification_holds": self.specification_holds,
            "string_stable": self.string_stable,
            "spacing_ratio": None if self.spacing_ratio is None else self.spacing_ratio.to_dict(),
            "position_ratio": self.position_ratio.to_dict(),
            "internally_stable": self.internally_stable,
            "delay_margin": _finite(self.delay_margin),
            "sufficient_delay_bound": self.sufficient_delay,
            "sufficient_conditions_hold": self.sufficient_conditions_hold,
            "h_min": self.h_min,
            "conditions": [c.to_dict() for c in self.conditions],
        }


@dataclass(frozen=True)
class Curves:
    """Magnitudes for the figures at frequencies ``omega`` [rad/s]."""

    omega: FloatArray
    r: int
    h_l: FloatArray  # (r, W): |H_l(jω)| for the platoon's r, l = 1..r
    position_ratio: FloatArray  # (N-1, W): |P_i/P_{i-1}|, i = 1..N-1
    spacing_ratio: FloatArray  # (N-2, W): |E_i/E_{i-1}|, i = 2..N-1


@dataclass(frozen=True)
class AnalysisReport:
    """The analysis of one config; ``str(report)`` reads, ``to_dict()`` serialises."""

    name: str
    config: Config = field(repr=False, compare=False)
    r: int  # the platoon's r: the largest r_i
    delay: float  # [s]
    vehicles: tuple[VehicleReport, ...]
    h_min: float | None  # for the vehicles with the platoon's r [s]
    hinf: tuple[HinfEntry, ...]  # H_l of a vehicle with the platoon's r
    platoon: PlatoonStability
    notes: tuple[str, ...]
    criterion: StringCriterion = DEFAULT  # the one ``--strict`` and the headline use
    # the sampled loop the simulator runs (platoonlab.analysis.sampled.with_sampled): its
    # analysis, the reason it was not made, or None when not asked for
    sampled: SampledAnalysis | str | None = field(default=None, compare=False)
    # its mean-square verdicts under Bernoulli loss (platoonlab.analysis.mean_square), the
    # reason they were not made, or None when not asked for
    mean_square: MeanSquare | str | None = field(default=None, compare=False)
    # the sufficient time-varying-delay test (platoonlab.analysis.robust_delay), the reason
    # it does not apply, or None when not asked for
    robust_delay: RobustDelay | str | None = field(default=None, compare=False)

    # --------------------------------------------------------------- verdicts
    @property
    def criteria(self) -> dict[StringCriterion, CriterionVerdict]:
        """Every string-stability criterion's verdict (:mod:`platoonlab.analysis.criteria`)."""
        return verdicts(self)

    @property
    def chosen(self) -> CriterionVerdict:
        """The verdict of :attr:`criterion`."""
        return self.criteria[self.criterion]

    @property
    def internally_stable(self) -> bool:
        """Exact, whole platoon, at the configured Δ."""
        return self.platoon.stable

    @property
    def delay_margin(self) -> float:
        """Exact, whole platoon [s]: stable for every Δ in [0, delay_margin)."""
        return self.platoon.delay_margin

    @property
    def delay_horizon(self) -> float:
        """How far [s] :attr:`stable_intervals` looks: max(10 s, 3 Δ, 3 margin if finite),
        shortened to the first :data:`HORIZON_EVENTS` crossing delays when crossings at
        high frequency repeat faster than that (their delays are 2π/ω apart)."""
        margin = self.delay_margin if math.isfinite(self.delay_margin) else 0.0
        horizon = max(10.0, 3.0 * self.delay, 3.0 * margin)
        return min(horizon, _nth_crossing_delay(self.platoon, HORIZON_EVENTS))

    @property
    def stable_intervals(self) -> tuple[tuple[float, float], ...]:
        """Exact: the delays in [0, delay_horizon] for which the platoon is stable [s]."""
        return self.platoon.stable_intervals(self.delay_horizon)

    @property
    def string_stable(self) -> bool:
        """Exact: internally stable and ``||E_i/E_{i-1}||∞ <= 1`` for every i >= 2."""
        return self.internally_stable and all(v.string_stable is not False for v in self.vehicles)

    @property
    def specification_holds(self) -> bool | None:
        """The paper's ``||H_l||∞ <= 1/r_i`` for every MPF vehicle; None if none is MPF."""
        flags = [v.specification_holds for v in self.vehicles if v.mpf]
        return all(flags) if flags else None

    @property
    def sufficient_conditions_hold(self) -> bool | None:
        """Theorem 1 (with the delay bound) and Theorem 2 for every vehicle; None if N/A."""
        flags = [v.sufficient_conditions_hold for v in self.vehicles]
        if any(f is None for f in flags):
            return None
        return all(bool(f) for f in flags)

    # --------------------------------------------------------------- output
    def to_dict(self) -> dict[str, Any]:
        """The JSON document of ``platoonlab analyze --json``; null margins are infinite."""
        return {
            "config": self.name,
            "delay": self.delay,
            "delay_own_state": self.config.controller.delay_own_state,
            "r": self.r,
            "h_min": self.h_min,
            "string_stable": self.string_stable,
            "internally_stable": self.internally_stable,
            "delay_margin": _finite(self.delay_margin),
            "sufficient_conditions_hold": self.sufficient_conditions_hold,
            "paper_specification_holds": self.specification_holds,
            "hinf": [e.to_dict() for e in self.hinf],
            "platoon": {
                "rhp_roots_at_zero_delay": self.platoon.rhp_at_zero,
                "rhp_roots": self.platoon.rhp,
                "root_at_origin": self.platoon.root_at_origin,
                "rightmost_root_at_zero_delay": self.platoon.rightmost_at_zero,
                "stable_delay_intervals": {
                    "horizon": self.delay_horizon,
                    "intervals": [list(iv) for iv in self.stable_intervals],
                },
                "crossings": [
                    {
                        "omega": c.omega,
                        "delay0": c.delay0,
                        "period": c.period,
                        "direction": c.direction,
                    }
                    for c in self.platoon.crossings
                ],
            },
            "vehicles": [v.to_dict() for v in self.vehicles],
            "conditions": [
                {"vehicle": v.index, **c.to_dict()} for v in self.vehicles for c in v.conditions
            ],
            "string_criterion": self.criterion.value,
            "string_stable_chosen": self.chosen.holds,
            "string_criteria": {c.value: v.to_dict() for c, v in self.criteria.items()},
            "verdict_kinds": VERDICT_KINDS,
            "notes": list(self.notes),
            **self._sampled_dict(),
            **self._mean_square_dict(),
            **self._robust_dict(),
        }

    def _robust_dict(self) -> dict[str, Any]:
        """The ``robust_delay`` block (sufficient only); absent when not asked for."""
        r = self.robust_delay
        if r is None:
            return {}
        if isinstance(r, str):
            return {"robust_delay": {"applies": False, "sufficient_only": True, "reason": r}}
        return {"robust_delay": r.to_dict()}

    def _mean_square_dict(self) -> dict[str, Any]:
        """The ``mean_square`` block; absent when not asked for."""
        m = self.mean_square
        if m is None:
            return {}
        if isinstance(m, str):
            return {"mean_square": {"applies": False, "reason": m}}
        return {"mean_square": m.to_dict()}

    def _sampled_dict(self) -> dict[str, Any]:
        """The ``sampled`` block, each answer beside the continuous one; absent when the
        sampled analysis was not asked for."""
        s = self.sampled
        if s is None:
            return {}
        if isinstance(s, str):
            return {"sampled": {"applies": False, "reason": s}}
        cont = {v.index: v for v in self.vehicles}
        block = s.to_dict()
        for veh in block["vehicles"]:
            c = cont[veh["index"]]
            veh["continuous"] = {
                "position_ratio": c.position_ratio.to_dict(),
                "spacing_ratio": None if c.spacing_ratio is None else c.spacing_ratio.to_dict(),
            }
        block["continuous"] = {
            "internally_stable": self.internally_stable,
            "delay_margin": _finite(self.delay_margin),
            "string_stable": self.string_stable,
        }
        return {"sampled": {"applies": True, **block}}

    def render(self, width: int = 110) -> str:
        """The readable report (rich tables rendered to text)."""
        from platoonlab.analysis.render import render

        return render(self, width=width)

    def __str__(self) -> str:
        return self.render()

    def curves(self, omega: FloatArray | None = None) -> Curves:
        """|H_l|, |P_i/P_{i-1}| and |E_i/E_{i-1}| on ``omega`` [rad/s] for the figures."""
        w = np.geomspace(1e-2, 1e3, 800) if omega is None else np.asarray(omega, np.float64)
        mpf = [v for v in self.vehicles if v.mpf and v.r == self.r]
        if mpf:
            p = loop_params(self.config, mpf[0].index)
            mags = np.abs(
                h_l(
                    w[None, :],
                    l=np.arange(1, p.r + 1)[:, None],
                    **p.as_kwargs(),
                )
            )
        else:
            mags = np.zeros((0, w.size))
        resp = ic_.frequency_response(self.config, w)
        return Curves(
            omega=w,
            r=self.r,
            h_l=mags,
            position_ratio=np.abs(resp.position_ratio).T,
            spacing_ratio=np.abs(resp.spacing_ratio).T,
        )

    def plot(self) -> Figure:
        """The magnitude-frequency figure (|H_l| with 1/r_i, and the per-vehicle ratios with
        1); nothing is written: ``platoonlab.plot.save(report.plot(), path)`` does."""
        if isinstance(self.sampled, SampledAnalysis):
            from platoonlab.plot.sampled import plot_report_sampled

            return plot_report_sampled(self)
        from platoonlab.plot.frequency import plot_report

        return plot_report(self)


VERDICT_KINDS: dict[str, str] = {
    "internally_stable": "exact: every root of det M(s) (whole platoon, true delay) in Re s < 0",
    "delay_margin": "exact: largest Δ* with internal stability for all Δ in [0, Δ*); null = inf",
    "string_stable": "exact: internally stable and ||E_i/E_{i-1}||∞ <= 1 for every i >= 2"
    " (the criterion 'error', whatever string_criterion says)",
    "string_stable_chosen": "exact: the criterion named by string_criterion (error, position,"
    " paper or all; see string_criteria for every one)",
    "paper_specification_holds": "exact norms of the paper's sufficient specification"
    " ||H_l||∞ <= 1/r_i (eq. string_stability_specification), MPF vehicles",
    "sufficient_conditions_hold": "sufficient only: Theorem 1 with its delay bound and"
    " Theorem 2 (eqs. internal_stability_conditions, internal_stability_specification,"
    " string_stability_conditions); null when a vehicle is not MPF",
    "h_min": "eq. hmin_criteria for the vehicles with the platoon's r",
}
