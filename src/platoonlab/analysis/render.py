"""The readable analysis report: rich tables rendered to plain text."""

from __future__ import annotations

import io
import math
from typing import TYPE_CHECKING

from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.laws import paper_law

if TYPE_CHECKING:
    from platoonlab.analysis.mean_square import MeanSquare
    from platoonlab.analysis.report import AnalysisReport, VehicleReport
    from platoonlab.analysis.sampled import SampledAnalysis


def _yes(flag: bool | None) -> str:
    return "n/a" if flag is None else ("yes" if flag else "NO")


def _sec(x: float | None) -> str:
    if x is None:
        return "n/a"
    return "inf" if math.isinf(x) else f"{x:.4f} s"


def _verdicts(rep: AnalysisReport) -> Table:
    t = Table(title="Verdicts (whole platoon)", box=box.SIMPLE_HEAD, title_justify="left")
    t.add_column("question", max_width=26)
    t.add_column("kind", max_width=16)
    t.add_column("answer")
    t.add_column("why")
    st = rep.platoon
    t.add_row(
        "internally stable",
        "EXACT",
        _yes(rep.internally_stable),
        f"{st.rhp} roots of det M(s) in Re s >= 0 at Δ = {rep.delay:g} s"
        + ("; a root at s = 0" if st.root_at_origin else ""),
    )
    t.add_row(
        "delay margin",
        "EXACT",
        _sec(rep.delay_margin),
        "stable for every Δ below it" if rep.delay_margin > 0 else "unstable at Δ = 0",
    )
    ivs = rep.stable_intervals
    t.add_row(
        "stable delays",
        "EXACT",
        " ∪ ".join(f"[{a:.4g}, {b:.4g})" for a, b in ivs) if ivs else "none",
        f"Δ in [0, {rep.delay_horizon:g}] s; an interval ending there may continue",
    )
    worst = max(
        (v.spacing_ratio for v in rep.vehicles if v.spacing_ratio is not None),
        key=lambda x: x.norm,
        default=None,
    )
    why = (
        "no follower i >= 2"
        if worst is None
        else (f"max ||E_i/E_(i-1)||∞ = {worst.norm:.4f} ({worst.name}) vs 1")
    )
    if not rep.internally_stable:
        why = "not internally stable; " + why
    t.add_row("string stable", "EXACT", _yes(rep.string_stable), why)
    others = [v.index for v in rep.vehicles if not v.mpf]
    not_mpf = f"not applicable to vehicles {others} (not predecessor-following)"
    if not paper_law(rep.config):
        not_mpf = (
            f"not applicable: controller {rep.config.controller.kind!r} is not the paper's law"
        )
    spec_bad = [
        f"veh {v.index} l={e.l}: {e.norm:.4f} > {e.bound:.4f}"
        for v in rep.vehicles
        for e in v.hinf
        if not e.holds
    ]
    t.add_row(
        "paper's spec ||H_l||∞ <= 1/r_i",
        "exact norm, sufficient spec",
        _yes(rep.specification_holds),
        escape("; ".join(spec_bad))
        if spec_bad
        else (not_mpf if rep.specification_holds is None else "every l of every MPF vehicle"),
    )
    cond_bad = [
        f"veh {v.index} {c.name}"
        for v in rep.vehicles
        for c in v.conditions
        if not c.holds and c.name.startswith("theorem")
    ]
    t.add_row(
        "Theorem 1 + delay bound, Theorem 2",
        "SUFFICIENT",
        _yes(rep.sufficient_conditions_hold),
        escape(", ".join(cond_bad)) if cond_bad else (not_mpf if others else "all hold"),
    )
    t.add_row(
        "h_min (eq. hmin_criteria)",
        "SUFFICIENT",
        _sec(rep.h_min),
        f"for the MPF vehicles with r_i = {rep.r}" if rep.h_min is not None else not_mpf,
    )
    return t


def _criteria(rep: AnalysisReport) -> Table:
    t = Table(
        title=f"String stability by criterion (chosen: {rep.criterion.value}, --criterion)",
        box=box.SIMPLE_HEAD,
        title_justify="left",
    )
    for name in ("criterion", "definition", "holds", "margin", "tightest"):
        t.add_column(name)
    for crit, v in rep.criteria.items():
        m = v.margin
        t.add_row(
            crit.value + (" *" if crit is rep.criterion else ""),
            escape(v.definition),
            _yes(v.holds),
            "n/a" if m is None else ("inf" if m == math.inf else f"{m:+.4f}"),
            escape(v.worst),
        )
    return t


def _vehicles(rep: AnalysisReport) -> Table:
    t = Table(title="Per vehicle", box=box.SIMPLE_HEAD, title_justify="left")
    for name in (
        "i",
        "r_i",
        "listens to",
        "own loop stable",
        "exact Δ margin",
        "Thm 1 Δ bound",
        "Thm 1",
        "Thm 2",
        "||P_i/P_(i-1)||∞",
        "||E_i/E_(i-1)||∞",
    ):
        t.add_column(name, overflow="fold")
    for v in rep.vehicles:
        sr = v.spacing_ratio
        thm1 = [c.holds for c in v.conditions if c.name.startswith("theorem1")]
        thm2 = [c.holds for c in v.conditions if c.name.startswith("theorem2")]
        t.add_row(
            str(v.index),
            str(v.r),
            ",".join(map(str, v.neighbors)),
            _yes(v.internally_stable),
            _sec(v.delay_margin),
            _sec(v.sufficient_delay),
            _yes(all(thm1) if thm1 else None),
            _yes(all(thm2) if thm2 else None),
            f"{v.position_ratio.norm:.4f}",
            "n/a (i = 1)" if sr is None else f"{sr.norm:.4f} {'ok' if sr.holds else 'AMPLIFIES'}",
        )
    return t


def _hinf(rep: AnalysisReport) -> Table:
    t = Table(
        title="Paper's specification ||H_l||∞ <= 1/r_i (exact norms, eq. transfer_function_H)",
        box=box.SIMPLE_HEAD,
        title_justify="left",
    )
    for name in ("i", "l", "||H_l||∞", "peak ω [rad/s]", "1/r_i", "margin", "holds"):
        t.add_column(name, justify="right")
    for v in rep.vehicles:
        for e in v.hinf:
            t.add_row(
                str(v.index),
                str(e.l),
                f"{e.norm:.5f}",
                "0 (limit)" if e.omega == 0 else f"{e.omega:.4g}",
                f"{e.bound:.4f}",
                f"{e.margin:+.5f}",
                _yes(e.holds),
            )
    return t


def _conditions(v: VehicleReport) -> Table:
    t = Table(
        title=f"Vehicle {v.index} (r_i = {v.r}): sufficient conditions",
        box=box.SIMPLE_HEAD,
        title_justify="left",
    )
    t.add_column("name")
    t.add_column("condition")
    t.add_column("value", justify="right")
    t.add_column("holds")
    t.add_column("eq.")
    for c in v.conditions:
        t.add_row(
            escape(c.name),
            escape(f"{c.expression} {c.relation}"),
            f"{c.value:.6g}",
            _yes(c.holds),
            c.equation,
        )
    return t


def _norm(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.4f}"


def _sampled(rep: AnalysisReport, s: SampledAnalysis) -> Table:
    """The sampled loop ``s`` of ``rep`` beside the continuous answer."""
    t = Table(
        title=f"Sampled loop as simulated (EXACT, grid {s.base_step:g} s, hyperperiod"
        f" {s.hyperperiod:g} s, ω <= {s.nyquist:.4g} rad/s) beside the continuous answer",
        box=box.SIMPLE_HEAD,
        title_justify="left",
    )
    for name in ("question", "sampled", "continuous", "why (sampled)"):
        t.add_column(name)
    t.add_row(
        "internally stable",
        _yes(s.internally_stable),
        _yes(rep.internally_stable),
        f"spectral radius of the followers' monodromy {s.spectral_radius:.6f} vs 1",
    )
    t.add_row(
        "delay margin (uniform Δ)",
        _sec(s.delay_margin),
        _sec(rep.delay_margin),
        "none found"
        if math.isinf(s.delay_margin)
        else "first Δ with spectral radius 1" + f" (searched to {s.delay_searched_to:.4g} s)",
    )
    upper = "inf" if math.isinf(s.gain_margin_upper) else f"{s.gain_margin_upper:.4g}"
    t.add_row(
        "gain margins (all laws x g)",
        f"{s.gain_margin_lower:.4g} < g < {upper}",
        "n/a",
        "stable for every factor g between them",
    )
    err = s.criterion("error")
    pos = s.criterion("position")
    t.add_row(
        "string stable (error)", _yes(err["holds"]), _yes(rep.string_stable), escape(err["worst"])
    )
    cont_pos = rep.criteria[StringCriterion.POSITION].holds
    t.add_row("string stable (position)", _yes(pos["holds"]), _yes(cont_pos), escape(pos["worst"]))
    cont = {v.index: v for v in rep.vehicles}
    for v in s.vehicles:
        c = cont[v.index]
        t.add_row(
            f"veh {v.index} ||P_i/P_(i-1)||",
            _norm(v.position_ratio.norm),
            f"{c.position_ratio.norm:.4f}",
            _omega(v.position_ratio.omega),
        )
        if v.spacing_ratio is not None and c.spacing_ratio is not None:
            t.add_row(
                f"veh {v.index} ||E_i/E_(i-1)||",
                _norm(v.spacing_ratio.norm),
                f"{c.spacing_ratio.norm:.4f}",
                _omega(v.spacing_ratio.omega),
            )
    return t


def _mean_square(m: MeanSquare) -> Table:
    """The mean-square verdicts ``m`` under the configured loss."""
    ge = m.model != "bernoulli"
    t = Table(
        title=f"Mean square under {'Gilbert-Elliott' if ge else 'Bernoulli'} loss with hold"
        + (", each link's age a mode (timeout fallback, prediction)" if m.age_chain else "")
        + " (EXACT for the linear sampled loop)",
        box=box.SIMPLE_HEAD,
        title_justify="left",
    )
    for name in ("question", "answer", "why"):
        t.add_column(name)
    loss = max(m.loss, default=0.0)
    t.add_row(
        f"mean-square stable at {'stationary ' if ge else ''}loss {loss:g}",
        _yes(m.stable),
        f"second-moment radius {m.second_moment_radius:.6f} vs 1"
        f" (loss-free {m.loss_free_radius:.6f} = ρ²)"
        + (f"; {m.modes} Markov modes" if ge else "")
        + (f"; age chain, largest block {m.modes} modes" if m.age_chain else ""),
    )
    if m.loss_margin is not None:
        margin = "every q < 1" if m.loss_margin >= 1.0 else f"q < {m.loss_margin:.4g}"
        t.add_row("largest uniform loss, MS stable", margin, "scan and bisection of ρ₂ = 1")
    if m.ge_margin is not None:
        t.add_row(
            "largest p_gb (good -> bad), MS stable",
            "every p_gb <= 1" if m.ge_margin >= 1.0 else f"p_gb < {m.ge_margin:.4g}",
            "every Gilbert-Elliott link, its p_bg kept; scan and bisection of ρ₂ = 1",
        )
    if m.vehicles is not None:
        t.add_row(
            "mean-square string stable",
            _yes(bool(m.string_stable)),
            "every sup sqrt(E|e_i|²/E|e_(i-1)|²) <= 1, i >= 2, ω < π/T_H",
        )
        for v in m.vehicles:
            for g in (v.position_gain, v.spacing_gain):
                if g is not None:
                    t.add_row(
                        f"veh {v.index} MS gain {g.name}",
                        f"{_norm(g.norm)} {_omega(g.omega)}",
                        f"loss-free {_norm(g.loss_free)} {_omega(g.loss_free_omega)}",
                    )
    sm = m.string_margin
    if sm is not None:
        per = ", ".join(f"veh {i}: {_loss_bound(q)}" for i, q in sm.per_vehicle)
        t.add_row(
            "largest uniform loss, MS string stable",
            _loss_bound(sm.overall),
            f"scan and bisection of each E_i/E_(i-1) gain = 1 ({per})"
            + ("; a lower bound" if sm.unsolved else ""),
        )
    return t


def _loss_bound(q: float) -> str:
    """A loss margin as the set of q it covers."""
    if q >= 1.0:
        return "every q < 1"
    return "none (fails at q = 0)" if q <= 0.0 else f"q < {q:.4g}"


def _omega(w: float) -> str:
    if math.isnan(w):
        return "unbounded"
    return "at ω -> 0" if w == 0 else f"at {w:.4g} rad/s"


def render(rep: AnalysisReport, width: int = 110) -> str:
    """Render ``rep`` as plain text (no colour codes)."""
    buf = io.StringIO()
    con = Console(file=buf, width=width, color_system=None, force_terminal=False)
    cfg = rep.config
    con.print(
        f"platoonlab analyze: {rep.name} - {cfg.n} vehicles, topology {cfg.topology.name},"
        f" r = {rep.r}, Δ = {rep.delay:g} s, own states"
        f" {'delayed' if cfg.controller.delay_own_state else 'undelayed'}"
    )
    con.print(_verdicts(rep))
    con.print(_criteria(rep))
    con.print(_vehicles(rep))
    if any(v.hinf for v in rep.vehicles):
        con.print(_hinf(rep))
    for v in rep.vehicles:
        if v.conditions:
            con.print(_conditions(v))
    sampled_notes: tuple[str, ...] = ()
    if isinstance(rep.sampled, str):
        con.print(f"Sampled loop: not analysed: {escape(rep.sampled)}")
    elif rep.sampled is not None:
        con.print(_sampled(rep, rep.sampled))
        sampled_notes = rep.sampled.notes
    if isinstance(rep.mean_square, str):
        con.print(f"Mean square: not analysed: {escape(rep.mean_square)}")
    elif rep.mean_square is not None:
        con.print(_mean_square(rep.mean_square))
        sampled_notes = sampled_notes + rep.mean_square.notes
    if isinstance(rep.robust_delay, str):
        con.print(f"Time-varying delay (sufficient test): not analysed: {escape(rep.robust_delay)}")
    elif rep.robust_delay is not None:
        for line in rep.robust_delay.summary():
            con.print(escape(line))
        sampled_notes += tuple(f"time-varying delay: {n}" for n in rep.robust_delay.notes)
    con.print("Notes:")
    for note in rep.notes + sampled_notes:
        con.print(f"  - {escape(note)}")
    return buf.getvalue()
