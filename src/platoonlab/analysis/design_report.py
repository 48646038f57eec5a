"""A :class:`~platoonlab.analysis.design.DesignResult` as text, JSON and a config TOML."""

from __future__ import annotations

import math
from typing import Any

from platoonlab.analysis.criteria import DEFINITIONS
from platoonlab.analysis.design import DesignResult, Evaluation
from platoonlab.config import loads


def _num(x: float | None, unit: str = "") -> str:
    if x is None or math.isnan(x):
        return "n/a"
    return "inf" if math.isinf(x) else f"{x:.4g}{unit}"


def to_dict(res: DesignResult) -> dict[str, Any]:
    """The JSON document of ``platoonlab design --json``."""
    p = res.problem
    return {
        "config": p.config.source.name if p.config.source is not None else None,
        "objective": p.objective.value,
        "criterion": p.criterion.value,
        "criterion_definition": DEFINITIONS[p.criterion],
        "feasible": res.feasible,
        "reason": res.reason or None,
        "bounds": {k: list(v) for k, v in p.bounds.items()},
        "robust": [{"name": r.name, "lo": r.lo, "hi": r.hi} for r in p.robust],
        "min_delay_margin": p.min_delay_margin,
        "vehicles_covered": p.vehicles,
        "design" if res.feasible else "closest": res.design.to_dict(),
        "original": res.original.to_dict(),
        "headways_tried": [{"h": h, "feasible": ok} for h, ok in res.headways],
        "gains": "per-vehicle" if res.design.point.vehicles else "shared",
        "verification": [v.to_dict() for v in res.verifications],
        "notes": list(res.notes),
    } | _spacing_dict(res)


def _spacing_dict(res: DesignResult) -> dict[str, Any]:
    """The spacing-error constraint's entries, only when ``--max-spacing-error`` was given."""
    limit = res.problem.spacing
    if limit is None:
        return {}
    return {"max_spacing_error": limit.limit, "simulated_candidates": limit.runs}


def _prefixes(res: DesignResult) -> str:
    """For per-follower gains over a robust platoon size: how a smaller platoon uses them."""
    rng = res.problem.range_of("vehicles")
    n = len(res.design.point.vehicles) + 1
    if rng is None or not res.design.point.vehicles:
        return ""
    return (
        f"per-follower gains for N = {n}; a platoon of n vehicles ({int(rng.lo)} <= n <= {n})"
        f" uses followers 1..n-1 (its prefix: nobody listens backwards, so every n holds)"
    )


def _row(name: str, e: Evaluation) -> str:
    pt = e.point
    per = "".join(
        f"\n  {'':<9} vehicle {i}: kp = {g[0]:.4g}, kv = {g[1]:.4g}, ka = {g[2]:.4g}"
        for i, g in enumerate(pt.vehicles, start=1)
    )
    margins = "  ".join(f"{k} {_num(v)}" for k, v in e.margins.items())
    return (
        f"  {name:<9} kp = {pt.kp:<8.4g} kv = {pt.kv:<8.4g} ka = {pt.ka:<8.4g}"
        f" h = {pt.h:.4g} s\n"
        f"  {'':<9} margins (1 - norm/bound): {margins}\n"
        f"  {'':<9} delay margin {_num(e.delay_margin, ' s')}, ||P_(N-1)/P_0||∞ ="
        f" {_num(e.peak)}, J = {_num(e.objective)}\n"
        f"  {'':<9} worst case τ = {e.worst.tau:g} s, Δ = {e.worst.delay:g} s,"
        f" N = {e.worst.vehicles}: {e.binding}"
        + (
            ""
            if e.max_spacing_error is None
            else f"\n  {'':<9} simulated largest spacing error {_num(e.max_spacing_error, ' m')}"
        )
        + per
    )


def render(res: DesignResult) -> str:
    """The readable report."""
    p = res.problem
    lines = [
        f"platoonlab design: objective {p.objective.value}, criterion {p.criterion.value}"
        f" ({DEFINITIONS[p.criterion]}), N = {p.vehicles} (covers 2..{p.vehicles})",
    ]
    if p.robust:
        lines.append(
            "robust over: " + ", ".join(f"{r.name} in [{r.lo:g}, {r.hi:g}]" for r in p.robust)
        )
    if p.spacing is not None:
        lines.append(
            f"constraint: every |spacing error| <= {p.spacing.limit:g} m in the simulation of the"
            f" config's leader profile ({p.spacing.runs} candidates simulated in the search)"
        )
    lines.extend(f"note: {n}" for n in res.notes)
    if _prefixes(res):
        lines.append(_prefixes(res))
    if res.feasible:
        pt = res.design.point
        head = (
            f"shortest feasible headway h = {pt.h:.3f} s"
            if p.objective.value == "headway"
            else f"best margins at h = {pt.h:.3f} s"
        )
        lines.append(f"FEASIBLE: {head}")
        lines.append(_row("design", res.design))
    else:
        lines.append(f"INFEASIBLE: {res.reason}")
        lines.append(_row("closest", res.design))
    lines.append(_row("original", res.original))
    if res.verifications:
        lines.append("verified by the full analyze (every vehicle, general interconnection):")
        for v in res.verifications:
            sc = v.scenario
            crit = "  ".join(
                f"{c.value} {'yes' if x.holds else ('n/a' if x.holds is None else 'NO')}"
                for c, x in v.verdicts.items()
            )
            lines.append(
                f"  τ = {sc.tau:g} s, Δ = {sc.delay:g} s, N = {sc.vehicles}:"
                f" internally stable {'yes' if v.internally_stable else 'NO'},"
                f" Δ* = {_num(v.delay_margin, ' s')}; {crit}"
            )
    if res.headways:
        tried = ", ".join(f"{h:.4g}{'+' if ok else '-'}" for h, ok in res.headways)
        lines.append(f"headways tried [s] (+ feasible, - not): {tried}")
    return "\n".join(lines) + "\n"


def toml_text(res: DesignResult) -> str:
    """The designed config as TOML, with the criteria it satisfies in comments."""
    from platoonlab.experiment.identified import dumps

    p = res.problem
    pt = res.design.point
    gains = (
        "; ".join(f"vehicle {i}: ({g[0]:.6g}, {g[1]:.6g}, {g[2]:.6g})"
                  for i, g in enumerate(pt.vehicles, start=1))
        if pt.vehicles
        else f"kp = {pt.kp:g}, kv = {pt.kv:g}, ka = {pt.ka:g}"
    )  # fmt: skip
    header = [
        "Designed by `platoonlab design`"
        + (f" from {p.config.source.name}" if p.config.source is not None else ""),
        f"objective {p.objective.value}: {gains}, h = {pt.h:g} s",
        f"criterion {p.criterion.value}: {DEFINITIONS[p.criterion]}",
    ]
    if p.robust:
        header.append(
            "holds over "
            + ", ".join(f"{r.name} in [{r.lo:g}, {r.hi:g}]" for r in p.robust)
            + f"; worst case τ = {res.design.worst.tau:g} s, Δ = {res.design.worst.delay:g} s"
        )
    if _prefixes(res):
        header.append(_prefixes(res))
    for v in res.verifications:
        sc = v.scenario
        held = [c.value for c, x in v.verdicts.items() if x.holds]
        header.append(
            f"analyze at τ = {sc.tau:g} s, Δ = {sc.delay:g} s, N = {sc.vehicles}: internally"
            f" stable, delay margin {_num(v.delay_margin, ' s')}, string stable under"
            f" {', '.join(held) if held else 'none'}"
        )
    header.append(
        f"original: kp = {res.original.point.kp:g}, kv = {res.original.point.kv:g},"
        f" ka = {res.original.point.ka:g}, h = {res.original.point.h:g} s"
    )
    text = dumps(res.config.to_dict(), header)
    loads(text)  # never hand out a config that does not load
    return text
