"""``analyze(config) -> AnalysisReport``: every vehicle and the whole platoon, both kinds.

For each follower: the paper's sufficient conditions and h_min
(:mod:`~platoonlab.analysis.conditions`), the exact ``||H_l||∞``
(:mod:`~platoonlab.analysis.frequency`) and own-loop delay margin
(:mod:`~platoonlab.analysis.margins`) when it is predecessor-following; for everyone the
exact ratio norms of the whole interconnection; for the platoon the exact internal
stability (:mod:`~platoonlab.analysis.platoon_stability`). A controller other than the
paper's linear law is analysed through its linearisation (:mod:`~platoonlab.analysis.laws`):
the exact verdicts only. See
:mod:`~platoonlab.analysis.report` for the definitions.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from platoonlab import bounds
from platoonlab.analysis import conditions as cond
from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.criteria import DEFAULT, StringCriterion
from platoonlab.analysis.frequency import hinf_h_l
from platoonlab.analysis.laws import paper_law, require_linearization
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.params import LoopParams, is_mpf_vehicle, loop_params
from platoonlab.analysis.platoon_stability import stability
from platoonlab.analysis.ratios import RatioNorm
from platoonlab.analysis.report import AnalysisReport, HinfEntry, VehicleReport
from platoonlab.config import Config
from platoonlab.errors import AnalysisError


def _vehicle(
    config: Config, i: int, ic: ic_.Interconnection, norms: ic_.StringNorms
) -> VehicleReport:
    mpf = paper_law(config) and is_mpf_vehicle(config, i)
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
            **p.as_kwargs(),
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
    own_loop = stability(ic.sub([m]))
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
    if not paper_law(config):
        notes.append(
            f"Controller {config.controller.kind!r} is analysed exactly through its"
            " linearisation (its linearize()): Theorem 1/2, h_min and H_l are the paper's"
            " linear law's and are not given; the exact whole-platoon verdicts are."
        )
    elif any(not v.mpf for v in vehicles):
        notes.append(
            "Some vehicles are not predecessor-following (MPF): Theorem 1/2 and H_l do not apply"
            " to them; only the exact whole-platoon verdicts do."
        )
    return tuple(notes)


Progress = Callable[[str, int, int], None]
"""``progress(stage, done, total)``: called as each stage of :func:`analyze` starts/ends."""


def _silent(stage: str, done: int, total: int) -> None:
    """The default progress: nothing."""


def check_size(config: Config) -> None:
    """Refuse, before any work, a platoon larger than :data:`bounds.ANALYZE_VEHICLES_MAX`."""
    if config.n > bounds.ANALYZE_VEHICLES_MAX:
        raise AnalysisError(
            f"platoon.vehicles: the exact analysis takes at most {bounds.ANALYZE_VEHICLES_MAX}"
            f" vehicles (its cost grows like N^4: N = 64 takes about 40 s), got {config.n};"
            " simulate a larger platoon instead"
        )


def analyze(
    config: Config, criterion: StringCriterion = DEFAULT, progress: Progress | None = None
) -> AnalysisReport:
    """Analyse ``config``: per vehicle and for the whole platoon, sufficient and exact.

    ``criterion`` names the string-stability criterion of the headline and of ``--strict``;
    every criterion is computed either way (:mod:`platoonlab.analysis.criteria`).

    ``progress`` hears of the three stages (string norms, each vehicle's loop, the whole
    platoon's internal stability). Floating-point overflow and 0/0 at extreme frequencies
    are part of the evaluation (a NaN magnitude counts as unbounded), so they are silenced.
    """
    require_linearization(config)
    check_size(config)
    report = progress or _silent
    with np.errstate(all="ignore"):
        ic = ic_.build(config)
        report("string norms", 0, 3)
        norms = ic_.string_norms(ic)
        report("each vehicle's loop", 1, 3)
        vehicles = tuple(_vehicle(config, i, ic, norms) for i in range(1, config.n))
        report("internal stability", 2, 3)
        platoon = stability(ic)
        report("done", 3, 3)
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
        platoon=platoon,
        notes=_notes(config, vehicles),
        criterion=criterion,
    )
