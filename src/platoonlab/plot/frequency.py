"""Magnitude-frequency figures of the analysis (fig. ``two_pf_sim_string_stability``).

Left: the paper's diagram, |H_l(jω)| for l = 1..r with the bound 1/r (eq.
``string_stability_specification``). Right: the general case from the whole
interconnection, |E_i/E_{i-1}| (solid) and |P_i/P_{i-1}| (dashed) per vehicle with the
bound 1. Figures are built with ``matplotlib.figure.Figure`` (no pyplot, no GUI backend:
the Agg canvas renders them); the functions return the Figure and never show it.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import matplotlib as mpl
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from platoonlab.errors import InputError

if TYPE_CHECKING:
    from platoonlab.analysis.report import AnalysisReport, Curves


def plot_h_l(curves: Curves, ax: Axes, title: str = "") -> Axes:
    """|H_l(jω)| for l = 1..r and the 1/r line on ``ax``."""
    for l, mag in enumerate(curves.h_l, start=1):  # noqa: E741 - the paper's index l
        ax.semilogx(curves.omega, mag, lw=1.8, label=f"$|H_{l}(j\\omega)|$")
    bound = 1.0 / curves.r
    ax.axhline(bound, color="k", ls="--", lw=1.2, label=f"bound $1/r$ = {bound:g}")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    ax.set_title(title or f"paper's specification, vehicles with r_i = {curves.r}")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    return ax


def plot_ratios(curves: Curves, ax: Axes, title: str = "") -> Axes:
    """|E_i/E_{i-1}| (solid) and |P_i/P_{i-1}| (dashed) per vehicle, and the line 1."""
    colors = mpl.rcParams["axes.prop_cycle"].by_key()["color"]
    for m, mag in enumerate(curves.position_ratio):
        i = m + 1
        ax.semilogx(
            curves.omega,
            mag,
            ls="--",
            lw=1.2,
            color=colors[m % len(colors)],
            label=f"$|P_{i}/P_{i - 1}|$",
        )
    for m, mag in enumerate(curves.spacing_ratio):
        i = m + 2
        ax.semilogx(
            curves.omega,
            mag,
            ls="-",
            lw=1.8,
            color=colors[(m + 1) % len(colors)],
            label=f"$|E_{i}/E_{i - 1}|$",
        )
    ax.axhline(1.0, color="k", ls=":", lw=1.2, label="bound 1")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel("magnitude [-]")
    ax.set_title(title or "whole platoon (exact)")
    ax.set_ylim(bottom=0)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="best", fontsize="small", ncol=2)
    return ax


def plot_report(report: AnalysisReport) -> Figure:
    """Both panels for ``report``; the title names the config."""
    curves = report.curves()
    fig = Figure(figsize=(11.0, 4.4), layout="constrained")
    ax_h, ax_r = fig.subplots(1, 2)
    if curves.h_l.size:
        plot_h_l(curves, ax_h)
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


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` to ``path`` atomically (temp file, then rename); parents are created."""
    fmt = path.suffix.lstrip(".").lower() or "png"
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".{fmt}", dir=path.parent)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the figure: {exc.strerror}") from None
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format=fmt, dpi=150)
        Path(tmp).chmod(0o644)
        Path(tmp).replace(path)
    except (OSError, ValueError) as exc:
        with contextlib.suppress(OSError):
            Path(tmp).unlink()
        raise InputError(f"{path}: cannot write the figure: {exc}") from None
    return path
