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
    vehicle; it is itself only a sufficient condition for the spacing-error criterion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.analysis import conditions as cond
from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.frequency import h_l, hinf_h_l
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.params import LoopParams, is_mpf_vehicle, loop_params, require_linear
from platoonlab.analysis.peaks import FloatArray
from platoonlab.config import Config

if TYPE_CHECKING:
    from matplotlib.figure import Figure

STRING_TOL = 1e-9  # relative slack when comparing a norm with its bound [-]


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
class RatioNorm:
    """An exact ``||G||∞`` from the interconnection, e.g. ``E_3/E_2``, against 1."""

    name: str
    norm: float
    omega: float  # [rad/s]

    @property
    def holds(self) -> bool:
        return self.norm <= 1 + STRING_TOL

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "norm": _finite(self.norm),
            "omega": _finite(self.omega),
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
    platoon: ic_.PlatoonStability
    notes: tuple[str, ...]

    # --------------------------------------------------------------- verdicts
    @property
    def internally_stable(self) -> bool:
        """Exact, whole platoon, at the configured Δ."""
        return self.platoon.stable

    @property
    def delay_margin(self) -> float:
        """Exact, whole platoon [s]: stable for every Δ in [0, delay_margin)."""
        return self.platoon.delay_margin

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
                "crossings": [
                    {
                        "omega": c.omega,
                        "delay0": c.delay0,
                        "period": c.period,
                        "direction": c.direction,
                        "multiplicity": c.multiplicity,
                    }
                    for c in self.platoon.crossings
                ],
            },
            "vehicles": [v.to_dict() for v in self.vehicles],
            "conditions": [
                {"vehicle": v.index, **c.to_dict()} for v in self.vehicles for c in v.conditions
            ],
            "verdict_kinds": VERDICT_KINDS,
            "notes": list(self.notes),
        }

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
                    tau=p.tau,
                    kp=p.kp,
                    kv=p.kv,
                    ka=p.ka,
                    h=p.h,
                    delay=p.delay,
                    r=p.r,
                    l=np.arange(1, p.r + 1)[:, None],
                    delay_own_state=p.delay_own_state,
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

    def plot(self, path: str | Path | None = None) -> Figure:
        """The figure (|H_l| with 1/r, and the per-vehicle ratios with 1); saved if ``path``."""
        from platoonlab.plot.frequency import plot_report, save_figure

        fig = plot_report(self)
        if path is not None:
            save_figure(fig, Path(path))
        return fig


VERDICT_KINDS: dict[str, str] = {
    "internally_stable": "exact: every root of det M(s) (whole platoon, true delay) in Re s < 0",
    "delay_margin": "exact: largest Δ* with internal stability for all Δ in [0, Δ*); null = inf",
    "string_stable": "exact: internally stable and ||E_i/E_{i-1}||∞ <= 1 for every i >= 2",
    "paper_specification_holds": "exact norms of the paper's sufficient specification"
    " ||H_l||∞ <= 1/r_i (eq. string_stability_specification), MPF vehicles",
    "sufficient_conditions_hold": "sufficient only: Theorem 1 with its delay bound and"
    " Theorem 2 (eqs. internal_stability_conditions, internal_stability_specification,"
    " string_stability_conditions); null when a vehicle is not MPF",
    "h_min": "eq. hmin_criteria for the vehicles with the platoon's r",
}


# ------------------------------------------------------------------- analysis
def _vehicle(
    config: Config, i: int, ic: ic_.Interconnection, norms: ic_.StringNorms
) -> VehicleReport:
    mpf = is_mpf_vehicle(config, i)
    m = i - 1
    position = RatioNorm(
        f"P{i}/P{i - 1}", float(norms.position.norm[m]), float(norms.position.omega[m])
    )
    spacing = (
        RatioNorm(
            f"E{i}/E{i - 1}", float(norms.spacing.norm[m - 1]), float(norms.spacing.omega[m - 1])
        )
        if i >= 2
        else None
    )
    if mpf:
        p = loop_params(config, i)
        own = loop_stability(
            tau=p.tau,
            kp=p.kp,
            kv=p.kv,
            ka=p.ka,
            h=p.h,
            delay=p.delay,
            r=p.r,
            delay_own_state=p.delay_own_state,
        )
        stable, margin = bool(own.stable), float(own.delay_margin)
        return VehicleReport(
            index=i,
            r=p.r,
            neighbors=config.topology.neighbors[i],
            mpf=True,
            conditions=cond.all_conditions(p),
            h_min=cond.h_min(p.tau, p.ka, p.delay, p.r),
            sufficient_delay=cond.sufficient_delay(p),
            hinf=_hinf_entries(p),
            internally_stable=stable,
            delay_margin=margin,
            position_ratio=position,
            spacing_ratio=spacing,
        )
    own_loop = ic_.stability(ic.sub([m]))
    return VehicleReport(
        index=i,
        r=len(config.topology.predecessors(i)),
        neighbors=config.topology.neighbors[i],
        mpf=False,
        conditions=(),
        h_min=None,
        sufficient_delay=None,
        hinf=(),
        internally_stable=own_loop.stable,
        delay_margin=own_loop.delay_margin,
        position_ratio=position,
        spacing_ratio=spacing,
    )


def _hinf_entries(p: LoopParams) -> tuple[HinfEntry, ...]:
    ls = np.arange(1, p.r + 1)
    peak = hinf_h_l(
        tau=p.tau,
        kp=p.kp,
        kv=p.kv,
        ka=p.ka,
        h=p.h,
        delay=p.delay,
        r=p.r,
        l=ls,
        delay_own_state=p.delay_own_state,
    )
    return tuple(
        HinfEntry(l=int(l), norm=float(n), omega=float(w), bound=1.0 / p.r)
        for l, n, w in zip(ls, peak.norm, peak.omega, strict=True)  # noqa: E741
    )


def _notes(config: Config, vehicles: tuple[VehicleReport, ...]) -> tuple[str, ...]:
    notes = [
        "Theorem 1/2 and h_min are sufficient conditions: when they fail the platoon may still"
        " be stable; the exact verdicts decide.",
        "The paper's specification ||H_l||∞ <= 1/r_i bounds each coupling of vehicle i to"
        " its predecessors (eq. transfer_function_H) with i's own r_i (r_1 = 1 in MPF); it is"
        " a different, conservative criterion from the exact ||E_i/E_(i-1)||∞ <= 1 of the"
        " whole interconnection, and the two can disagree.",
        "Continuous-time analysis with the uniform delay comms.delay; sampling, jitter, loss"
        " and per-link delays are not part of it.",
        "Theorem 1's 4th condition is read kv + kp h >= kp tau (the paper prints a stray"
        " parenthesis).",
    ]
    if not config.controller.delay_own_state:
        notes.append(
            "controller.delay_own_state = false: own states undelayed; for predecessor-only"
            " topologies the loop is then delay-independent."
        )
    if any(c.delay is not None for c in config.comms.links):
        notes.append("comms.links per-link delays are ignored: the analysis uses comms.delay.")
    for v in vehicles:
        gains_ok = all(
            c.holds for c in v.conditions if c.name in {f"theorem1.{k}" for k in range(1, 5)}
        )
        bound = v.sufficient_delay
        if v.mpf and gains_ok and bound is not None and bound > v.delay_margin:
            notes.append(
                f"Vehicle {v.index}: Theorem 1's conditions hold and its bound promises"
                f" stability for Δ < {bound:.4g} s, but the exact margin is"
                f" {v.delay_margin:.4g} s: the printed theorem is not sufficient here."
            )
    failing_spec = [v.index for v in vehicles if v.specification_holds is False]
    amplifying = [v.index for v in vehicles if v.string_stable is False]
    if failing_spec and not amplifying and all(v.internally_stable for v in vehicles):
        notes.append(
            f"Disagreement: the paper's specification fails for vehicles {failing_spec}, yet"
            " no spacing error amplifies along the string (exact): the specification is"
            " sufficient, not necessary."
        )
    if amplifying and not failing_spec and any(v.mpf for v in vehicles):
        notes.append(
            f"Disagreement: spacing errors amplify at vehicles {amplifying} (exact) although"
            " the paper's per-vehicle specification holds: it constrains each H_l with the"
            " vehicle's own parameters, not the whole heterogeneous or mixed interconnection."
        )
    tau_h_gains = {(v.tau, v.headway, v.gains) for v in config.vehicles[1:]}
    if len(tau_h_gains) > 1:
        notes.append(
            "Heterogeneous platoon: each vehicle's H_l and conditions use its own tau, h and"
            " gains in the paper's homogeneous formulas; the exact verdicts use the true"
            " interconnection."
        )
    if any(not v.mpf for v in vehicles):
        notes.append(
            "Some vehicles are not predecessor-following (MPF): Theorem 1/2 and H_l do not apply"
            " to them; only the exact whole-platoon verdicts do."
        )
    return tuple(notes)


def analyze(config: Config) -> AnalysisReport:
    """Analyse ``config``: per vehicle and for the whole platoon, sufficient and exact."""
    require_linear(config)
    ic = ic_.build(config)
    norms = ic_.string_norms(ic)
    vehicles = tuple(_vehicle(config, i, ic, norms) for i in range(1, config.n))
    r = max(v.r for v in vehicles)
    top = [v for v in vehicles if v.mpf and v.r == r]
    h_min = max((v.h_min for v in top if v.h_min is not None), default=None)
    name = config.source.stem if config.source is not None else "config"
    return AnalysisReport(
        name=name,
        config=config,
        r=r,
        delay=config.delay,
        vehicles=vehicles,
        h_min=h_min,
        hinf=top[0].hinf if top else (),
        platoon=ic_.stability(ic),
        notes=_notes(config, vehicles),
    )
