"""The sampled loop's |P_i/P_{i-1}| over the continuous one (the effect of the rates).

Left and middle: the continuous report's panels (:mod:`platoonlab.plot.frequency`); right:
per vehicle the sampled ratio of the steady forcing-frequency components (solid, up to
π/T_H) over the continuous |P_i/P_{i-1}(jω)| (dashed), with the bound 1. Returns the
Figure; nothing is shown or written (``platoonlab.plot.save`` writes).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from platoonlab.plot.colors import palette
from platoonlab.plot.frequency import DPI, h_l_groups, plot_h_l, plot_ratios

if TYPE_CHECKING:
    from platoonlab.analysis.report import AnalysisReport
    from platoonlab.analysis.sampled import SampledAnalysis


def plot_overlay(report: AnalysisReport, sampled: SampledAnalysis, ax: Axes) -> Axes:
    """Sampled (solid) and continuous (dashed) |P_i/P_{i-1}| of every follower on ``ax``."""
    from platoonlab.analysis.interconnection import frequency_response
    from platoonlab.analysis.sampled import position_curves

    w = np.geomspace(1e-2, sampled.nyquist * (1 - 1e-9), 400)
    cont = np.abs(frequency_response(report.config, w).position_ratio).T
    samp = position_curves(report.config, w) if sampled.internally_stable else None
    pal = palette(range(1, cont.shape[0] + 1))
    for m in range(cont.shape[0]):
        i = m + 1
        color = pal.color(i)
        ax.semilogx(
            w,
            cont[m],
            ls="--",
            lw=1.0,
            color=color,
            label=pal.label(f"$|P_{i}/P_{i - 1}|$ continuous"),
        )
        if samp is not None:
            ax.semilogx(
                w,
                samp[m],
                ls="-",
                lw=1.6,
                color=color,
                label=pal.label(f"$|P_{i}/P_{i - 1}|$ sampled"),
            )
    ax.axhline(1.0, color="k", ls=":", lw=1.2, label="bound 1")
    ax.axvline(sampled.nyquist, color="0.5", ls="-.", lw=1.0, label="π/T_H")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    title = f"sampled loop (T_H = {sampled.hyperperiod:g} s) vs continuous"
    if samp is None:
        title += ": sampled loop UNSTABLE"
    ax.set_title(title)
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small", ncol=2)
    return ax


def plot_report_sampled(report: AnalysisReport) -> Figure:
    """The continuous report's two panels and the sampled overlay."""
    from platoonlab.analysis.sampled import SampledAnalysis

    sampled = report.sampled
    if not isinstance(sampled, SampledAnalysis):
        raise ValueError("the report has no sampled analysis")
    curves = report.curves()
    groups = h_l_groups(report, curves.omega)
    fig = Figure(figsize=(18.0, 4.8), dpi=DPI, layout="constrained")
    ax_h, ax_r, ax_s = fig.subplots(1, 3)
    if groups:
        plot_h_l(groups, curves.omega, ax_h)
    else:
        ax_h.text(0.5, 0.5, "no MPF vehicle: H_l does not apply", ha="center", va="center")
        ax_h.set_axis_off()
    plot_ratios(curves, ax_r)
    plot_overlay(report, sampled, ax_s)
    fig.suptitle(
        f"{report.name}: continuous (exact) and sampled (as simulated) frequency responses,"
        f" Δ = {report.delay:g} s"
    )
    return fig
