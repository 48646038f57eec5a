"""Magnitude-frequency figures of the analysis (fig. ``two_pf_sim_string_stability``).

Left: the paper's diagram, |H_l(jω)| for l = 1..r_i with the bound 1/r_i (eq.
``string_stability_specification``), for every distinct loop of the MPF followers (the
first followers have r_i = min(r, i) < r; in the paper's platoon vehicle 1 has r_1 = 1 and
is the one that fails the specification). Right: the general case from the whole
interconnection, |E_i/E_{i-1}| (solid) and |P_i/P_{i-1}| (dashed) per vehicle with the
bound 1. Figures are built with ``matplotlib.figure.Figure`` (no pyplot, no GUI backend:
the Agg canvas renders them); the functions return the Figure and never show it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from platoonlab.plot.colors import MANY, palette, ramp, rgba

if TYPE_CHECKING:
    from platoonlab.analysis.params import LoopParams
    from platoonlab.analysis.report import AnalysisReport, Curves

FloatArray = npt.NDArray[np.float64]

DPI = 150
"""Resolution of the figure when saved [dots per inch]."""


@dataclass(frozen=True)
class HGroup:
    """The MPF followers sharing one loop (the same r_i, tau, h, gains and Δ), so one set of
    curves |H_l(jω)|, l = 1..r_i (eq. ``transfer_function_H``), against the bound 1/r_i."""

    r: int  # r_i
    vehicles: tuple[int, ...]
    mags: FloatArray  # (r_i, W)

    @property
    def who(self) -> str:
        """The vehicles as text: ``vehicle 1``, ``vehicles 2-3`` or ``vehicles 2, 5, 9``."""
        v = self.vehicles
        if len(v) == 1:
            return f"vehicle {v[0]}"
        if v == tuple(range(v[0], v[-1] + 1)):
            return f"vehicles {v[0]}–{v[-1]}"
        return "vehicles " + ", ".join(str(i) for i in v)


def h_l_groups(report: AnalysisReport, omega: FloatArray) -> tuple[HGroup, ...]:
    """|H_l(jω)| on ``omega`` [rad/s] for every distinct loop of the platoon's MPF
    followers, by increasing r_i (vehicle 1 with r_1 = 1 first)."""
    from platoonlab.analysis.frequency import h_l
    from platoonlab.analysis.params import loop_params

    members: dict[LoopParams, list[int]] = {}
    for veh in report.vehicles:
        if veh.mpf:
            members.setdefault(loop_params(report.config, veh.index), []).append(veh.index)
    groups = []
    for p, vehicles in members.items():
        mags = h_l(
            omega[None, :],
            l=np.arange(1, p.r + 1)[:, None],
            **p.as_kwargs(),
        )
        groups.append(HGroup(r=p.r, vehicles=tuple(vehicles), mags=np.abs(mags)))
    return tuple(sorted(groups, key=lambda g: (g.r, g.vehicles)))


_L_STYLES = ("-", "--", "-.", ":")


def plot_h_l(groups: Sequence[HGroup], omega: FloatArray, ax: Axes, title: str = "") -> Axes:
    """|H_l(jω)| of every group with its bound 1/r_i on ``ax``.

    The paper's index l counts predecessors (H_l couples vehicle i to vehicle i - l), not
    vehicles, so each curve is named ``H_l, l=1 (r_i=2: vehicles 2–3)``. A group has the
    colour of its first vehicle and its bound the same colour, dotted; l sets the line
    style. With more than :data:`~platoonlab.plot.colors.MANY` curves the groups are
    coloured along a colormap of r_i with a colourbar and the legend keeps the line kinds.
    """
    n_curves = sum(g.r for g in groups)
    many = n_curves > MANY or any(g.vehicles[0] >= MANY for g in groups)
    rs = [g.r for g in groups]
    mappable = ramp(min(rs), max(rs)) if many and groups else None
    for g in groups:
        # a few groups: the colour of the group's first vehicle in the other figures
        color = rgba(mappable, g.r) if mappable is not None else f"C{g.vehicles[0]}"
        for l, mag in enumerate(g.mags, start=1):  # noqa: E741 - the paper's index l
            ax.semilogx(
                omega,
                mag,
                lw=1.8 if not many else 1.0,
                color=color,
                ls=_L_STYLES[(l - 1) % len(_L_STYLES)] if not many else "-",
                label=None if many else f"$|H_l|$, l={l} ($r_i$={g.r}: {g.who})",
            )
        ax.axhline(
            1.0 / g.r,
            color=color,
            ls=":",
            lw=1.2,
            label=None if many else f"bound $1/r_i$ = {1.0 / g.r:g} ($r_i$={g.r})",
        )
    if mappable is not None:
        ax.figure.colorbar(mappable, ax=ax, label="$r_i$ (predecessors heard)")
        ax.plot([], [], color="0.3", lw=1.0, label="$|H_l|$, l = 1..$r_i$ (colour: $r_i$)")
        ax.plot([], [], color="0.3", ls=":", lw=1.2, label="bound $1/r_i$ (colour: $r_i$)")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    ax.set_title(title or "paper's specification $\\|H_l\\|_\\infty \\leq 1/r_i$, per $r_i$")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_ratios(curves: Curves, ax: Axes, title: str = "") -> Axes:
    """|E_i/E_{i-1}| (solid) and |P_i/P_{i-1}| (dashed) per vehicle, and the line 1.

    Vehicle i has one colour for both of its ratios; beyond
    :data:`~platoonlab.plot.colors.MANY` vehicles a colormap with a colourbar.
    """
    n_p = curves.position_ratio.shape[0]
    pal = palette(range(1, n_p + 1))
    for m, mag in enumerate(curves.position_ratio):
        i = m + 1
        ax.semilogx(
            curves.omega,
            mag,
            ls="--",
            lw=1.2 if not pal.many else 0.8,
            color=pal.color(i),
            label=pal.label(f"$|P_{i}/P_{i - 1}|$"),
        )
    for m, mag in enumerate(curves.spacing_ratio):
        i = m + 2
        ax.semilogx(
            curves.omega,
            mag,
            ls="-",
            lw=1.8 if not pal.many else 1.0,
            color=pal.color(i),
            label=pal.label(f"$|E_{i}/E_{i - 1}|$"),
        )
    if pal.many:
        pal.colorbar(ax.figure, ax)  # type: ignore[arg-type]
        ax.plot([], [], color="0.3", ls="--", lw=0.8, label="$|P_i/P_{i-1}|$ (colour: i)")
        ax.plot([], [], color="0.3", ls="-", lw=1.0, label="$|E_i/E_{i-1}|$ (colour: i)")
    ax.axhline(1.0, color="k", ls=":", lw=1.2, label="bound 1")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    ax.set_title(title or "whole platoon (exact)")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small", ncol=1 if pal.many else 2)
    return ax


def plot_report(report: AnalysisReport) -> Figure:
    """Both panels for ``report``; the title names the config."""
    curves = report.curves()
    groups = h_l_groups(report, curves.omega)
    fig = Figure(figsize=(12.0, 4.8), dpi=DPI, layout="constrained")
    ax_h, ax_r = fig.subplots(1, 2)
    if groups:
        plot_h_l(groups, curves.omega, ax_h)
    else:
        ax_h.text(0.5, 0.5, "no MPF vehicle: H_l does not apply", ha="center", va="center")
        ax_h.set_axis_off()
    plot_ratios(curves, ax_r)
    if not report.internally_stable:
        verdict = "NOT internally stable: the curves are not H∞ gains"
    elif report.string_stable:
        verdict = "internally and string stable"
    else:
        verdict = "internally stable, NOT string stable"
    fig.suptitle(
        f"{report.name}: magnitude-frequency diagram, Δ = {report.delay:g} s"
        f" (exact verdict: {verdict})"
    )
    return fig
