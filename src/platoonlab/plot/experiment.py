"""Figures of a :class:`~platoonlab.experiment.compare.Comparison`, as in the paper.

* ``states_side_by_side.png``: (a) simulation beside (b) experiment, position relative to
  the leader, speed and acceleration (fig. ``two_pf_states``), shared axes per row;
* ``spacing_error_side_by_side.png``: the same for the spacing errors
  (fig. ``two_pf_spacing_error``);
* ``states_overlay.png`` / ``spacing_error_overlay.png``: experiment (thin, faded) and
  simulation (dashed, on top) on the same axes, one colour per vehicle;
* ``string_stability.png``: the empirical |E_i/E_{i-1}|(jω) (Welch; faint where the
  coherence is below 0.5) over the analytic curve of the same config.

Vehicle i has colour ``C{i}``; from :data:`platoonlab.plot.colors.MANY` vehicles on a
colormap with a colourbar instead of legend entries (:mod:`platoonlab.plot.colors`). Agg
backend through a :class:`~matplotlib.figure.Figure` of its own; never pyplot.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from platoonlab.plot.colors import Palette, palette

if TYPE_CHECKING:
    from platoonlab.experiment.compare import Comparison, Trajectories

DPI = 120
"""Resolution of the figures when saved [dots per inch]."""

Draw = Callable[["Comparison"], Figure | None]
FIGURES: dict[str, Draw] = {}
"""Registry: file stem -> function drawing that figure (None: nothing to draw)."""

STATES = (
    ("position", "position p_i − p_0 [m]"),
    ("speed", "speed v_i [m/s]"),
    ("acceleration", "acceleration a_i [m/s²]"),
)


def figure(name: str) -> Callable[[Draw], Draw]:
    def deco(fn: Draw) -> Draw:
        FIGURES[name] = fn
        return fn

    return deco


def _label(i: int) -> str:
    return "leader" if i == 0 else f"vehicle {i}"


def _colors(c: Comparison) -> Palette:
    """The followers' palette (the leader: ``C0``, or black on a colormap)."""
    return palette(range(1, c.experiment.position.shape[1]))


def _name(pal: Palette, i: int) -> str | None:
    """Legend label of vehicle ``i``: the leader always, followers when few."""
    return _label(i) if i == 0 else pal.label(_label(i))


def _new(rows: int, cols: int, width: float = 8.0) -> tuple[Figure, Any]:
    fig = Figure(figsize=(width, 1.0 + 2.3 * rows), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, sharex=True, sharey="row", squeeze=False)
    return fig, axes


def _style(ax: Any) -> None:
    ax.grid(True, alpha=0.3)


def _values(tr: Trajectories, quantity: str, i: int) -> Any:
    """What to draw: the leader's own relative position is 0 (its travel would swamp the
    followers' scale; the metrics keep it)."""
    if quantity == "position" and i == 0:
        return np.zeros_like(tr.t)
    return tr.get(quantity)[:, i]


def _vehicles(tr: Trajectories, quantity: str) -> range:
    return range(1 if quantity == "spacing_error" else 0, tr.position.shape[1])


def _legend(fig: Figure, ax: Any, pal: Palette, extra: list[Line2D] | None = None) -> None:
    pal.colorbar(fig, fig.axes)
    handles, labels = ax.get_legend_handles_labels()
    for h in extra or []:
        handles.append(h)
        labels.append(str(h.get_label()))
    fig.legend(handles, labels, loc="outside right upper", frameon=False)


@figure("states_side_by_side")
def states_side_by_side(c: Comparison) -> Figure:
    fig, axes = _new(3, 2, width=11.0)
    pal = _colors(c)
    for col, (tr, title) in enumerate(
        ((c.simulation, "(a) simulation"), (c.experiment, "(b) experiment"))
    ):
        for row, (q, ylabel) in enumerate(STATES):
            ax = axes[row, col]
            lw = 0.9 if tr is c.experiment else 1.3
            for i in _vehicles(tr, q):
                ax.plot(tr.t, _values(tr, q, i), color=pal.color(i), label=_name(pal, i), lw=lw)
            _style(ax)
            if col == 0:
                ax.set_ylabel(ylabel)
        axes[0, col].set_title(title)
        axes[-1, col].set_xlabel("time t [s]")
    fig.suptitle(
        "States (position relative to the leader, speed, acceleration): simulation and experiment"
    )
    _legend(fig, axes[0, 0], pal)
    return fig


@figure("spacing_error_side_by_side")
def spacing_error_side_by_side(c: Comparison) -> Figure:
    fig, axes = _new(1, 2, width=11.0)
    pal = _colors(c)
    for col, (tr, title) in enumerate(
        ((c.simulation, "(a) simulation"), (c.experiment, "(b) experiment"))
    ):
        ax = axes[0, col]
        for i in _vehicles(tr, "spacing_error"):
            ax.plot(tr.t, tr.spacing_error[:, i], color=pal.color(i), label=_name(pal, i), lw=1.2)
        ax.axhline(0.0, color="black", linewidth=0.6)
        _style(ax)
        ax.set_title(title)
        ax.set_xlabel("time t [s]")
    axes[0, 0].set_ylabel("spacing error e_i [m]")
    fig.suptitle("Spacing errors e_i = gap − (h v_i + d): simulation and experiment")
    _legend(fig, axes[0, 0], pal)
    return fig


def _EXP(pal: Palette, i: int) -> dict[str, Any]:  # noqa: N802 - a style, like a constant
    """The experiment in an overlay: thin and faded (it carries the sensor noise)."""
    return {"color": pal.color(i), "linewidth": 0.8, "alpha": 0.55, "label": _name(pal, i)}


def _SIM(pal: Palette, i: int) -> dict[str, Any]:  # noqa: N802
    """The simulation in an overlay: dashed and on top."""
    return {"color": pal.color(i), "linewidth": 1.7, "linestyle": "--", "zorder": 3}


def _kind_handles() -> list[Line2D]:
    return [
        Line2D([], [], color="0.3", linewidth=0.8, alpha=0.55, label="experiment"),
        Line2D([], [], color="0.3", linewidth=1.7, linestyle="--", label="simulation"),
    ]


@figure("states_overlay")
def states_overlay(c: Comparison) -> Figure:
    fig, axes = _new(3, 1)
    pal = _colors(c)
    for row, (q, ylabel) in enumerate(STATES):
        ax = axes[row, 0]
        for i in _vehicles(c.experiment, q):
            ax.plot(c.experiment.t, _values(c.experiment, q, i), **_EXP(pal, i))
            ax.plot(c.simulation.t, _values(c.simulation, q, i), **_SIM(pal, i))
        ax.set_ylabel(ylabel)
        _style(ax)
    axes[-1, 0].set_xlabel("time t [s]")
    axes[0, 0].set_title("States: experiment (thin) against simulation (dashed)")
    _legend(fig, axes[0, 0], pal, _kind_handles())
    return fig


@figure("spacing_error_overlay")
def spacing_error_overlay(c: Comparison) -> Figure:
    fig, axes = _new(1, 1)
    ax = axes[0, 0]
    pal = _colors(c)
    for i in _vehicles(c.experiment, "spacing_error"):
        ax.plot(c.experiment.t, c.experiment.spacing_error[:, i], **_EXP(pal, i))
        ax.plot(c.simulation.t, c.simulation.spacing_error[:, i], **_SIM(pal, i))
    ax.axhline(0.0, color="black", linewidth=0.6)
    ax.set_ylabel("spacing error e_i [m]")
    ax.set_xlabel("time t [s]")
    _style(ax)
    ax.set_title("Spacing errors: experiment (thin) against simulation (dashed)")
    _legend(fig, ax, pal, _kind_handles())
    return fig


@figure("string_stability")
def string_stability(c: Comparison) -> Figure | None:
    emp = c.empirical
    if emp is None or emp.omega.size == 0:
        return None
    fig, axes = _new(1, 1)
    ax = axes[0, 0]
    from platoonlab.experiment.stability import MIN_COHERENCE

    pal = _colors(c)
    for m in range(emp.ratio.shape[1]):
        i = m + 2
        trusted = emp.coherence[:, m] >= MIN_COHERENCE
        ax.loglog(emp.omega, emp.ratio[:, m], color=pal.color(i), alpha=0.25, linewidth=0.8)
        ax.loglog(
            emp.omega,
            np.where(trusted, emp.ratio[:, m], np.nan),
            color=pal.color(i),
            marker=".",
            linestyle="-",
            linewidth=1.0,
            markersize=4,
            label=pal.label(f"$|E_{i}/E_{i - 1}|$ experiment"),
        )
        if c.analytic_omega is not None and c.analytic_ratio is not None:
            ax.loglog(
                c.analytic_omega,
                c.analytic_ratio[:, m],
                color=pal.color(i),
                linestyle="--",
                linewidth=1.4,
                label=pal.label(f"$|E_{i}/E_{i - 1}|$ analytic"),
            )
    ax.axhline(1.0, color="black", linewidth=0.8, linestyle=":", label="string-stability bound 1")
    ax.set_xlabel("angular frequency ω [rad/s]")
    ax.set_ylabel(r"$|E_i(j\omega)\,/\,E_{i-1}(j\omega)|$")
    ax.set_title(f"Empirical string stability (Welch; faint: coherence < {MIN_COHERENCE})")
    _style(ax)
    ax.grid(True, which="minor", alpha=0.12)
    _legend(fig, ax, pal)
    return fig


def draw_all(c: Comparison) -> dict[str, Figure]:
    """Every registered figure that has something to show, by file stem (nothing is
    written)."""
    out = {}
    for name, draw in FIGURES.items():
        fig = draw(c)
        if fig is not None:
            out[name] = fig
    return out
