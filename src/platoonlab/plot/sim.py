"""Figures of a :class:`~platoonlab.sim.result.SimulationResult`, as in the paper.

* ``distance_travelled.png``: p_i(t) - p_i(0) (fig. ``two_pf_sim_distance_travelled``);
* ``states.png``: position relative to the leader (top panel), speed and acceleration
  (fig. ``two_pf_states`` (a)), the safety supervisor's interventions hatched in the
  vehicle's colour;
* ``spacing_error.png``: e_i = gap - (h v_i + d) of the followers (fig. ``two_pf_spacing_error``
  (a)), collisions marked, fallback episodes shaded in the vehicle's colour;
* ``leader_input_command.png``: the leader's commanded acceleration u_0
  (fig. ``leader_input_command``).

Vehicle i has colour ``C{i}`` in every figure; from :data:`platoonlab.plot.colors.MANY`
vehicles on the followers are coloured along a colormap with a colourbar instead of legend
entries (:mod:`platoonlab.plot.colors`). Uses matplotlib's Agg backend through a
:class:`~matplotlib.figure.Figure` of its own; never touches pyplot's global state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from platoonlab.plot.colors import Palette, palette

if TYPE_CHECKING:
    from platoonlab.sim.result import SimulationResult

DPI = 120
"""Resolution of the figures when saved [dots per inch]."""

FIGURES: dict[str, Callable[[SimulationResult], Figure]] = {}
"""Registry: file stem -> function drawing that figure."""


def figure(name: str) -> Callable[[Callable[[SimulationResult], Figure]], Any]:
    def deco(fn: Callable[[SimulationResult], Figure]) -> Callable[[SimulationResult], Figure]:
        FIGURES[name] = fn
        return fn

    return deco


def _label(i: int) -> str:
    return "leader" if i == 0 else f"vehicle {i}"


def _colors(res: SimulationResult) -> Palette:
    """The followers' palette; the leader gets ``C0`` (few vehicles) or black (many)."""
    return palette(range(1, res.n))


def _style(pal: Palette, i: int) -> dict[str, Any]:
    """Colour and legend label of vehicle ``i``: the leader is always in the legend."""
    return {"color": pal.color(i), "label": _label(i) if i == 0 else pal.label(_label(i))}


def _new(rows: int = 1) -> tuple[Figure, Any]:
    fig = Figure(figsize=(8.0, 2.6 + 2.2 * rows), dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def _finish(ax: Any, ylabel: str) -> None:
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)


def _legend(fig: Figure, ax: Any, pal: Palette) -> None:
    """The figure's legend (vehicles, when few, and events) and, for many, the colourbar."""
    pal.colorbar(fig, fig.axes if len(fig.axes) > 1 else ax)
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="outside right upper", frameon=False)


@figure("distance_travelled")
def distance_travelled(res: SimulationResult) -> Figure:
    fig, (ax,) = _new()
    pal = _colors(res)
    for i in range(res.n):
        ax.plot(res.t, res.p[:, i] - res.p[0, i], **_style(pal, i))
    _finish(ax, "distance travelled [m]")
    ax.set_xlabel("time t [s]")
    ax.set_title("Distance travelled by each vehicle")
    _legend(fig, ax, pal)
    return fig


@figure("states")
def states(res: SimulationResult) -> Figure:
    fig, axes = _new(3)
    pal = _colors(res)
    for i in range(res.n):
        axes[0].plot(res.t, res.p[:, i] - res.p[:, 0], **_style(pal, i))
        axes[1].plot(res.t, res.v[:, i], **_style(pal, i))
        axes[2].plot(res.t, res.a[:, i], **_style(pal, i))
    _finish(axes[0], "position p_i − p_0 [m]")
    _finish(axes[1], "speed v_i [m/s]")
    _finish(axes[2], "acceleration a_i [m/s²]")
    _mark_interventions(res, axes, pal)
    axes[2].set_xlabel("time t [s]")
    axes[0].set_title("Position relative to the leader")
    axes[1].set_title("Speed")
    axes[2].set_title("Acceleration")
    fig.suptitle("States of each vehicle")
    _legend(fig, axes[0], pal)
    return fig


def _mark_interventions(res: SimulationResult, axes: Any, pal: Palette) -> None:
    """Hatch the safety supervisor's interventions in the vehicle's colour on every axis."""
    for ep in res.interventions:
        for ax in axes:
            ax.axvspan(
                ep["start"], ep["start"] + ep["duration"], facecolor="none", hatch="//",
                edgecolor=pal.color(ep["vehicle"]), alpha=0.5, linewidth=0,
            )  # fmt: skip
    if res.interventions:
        axes[0].fill_between(
            [], [], facecolor="none", hatch="//", edgecolor="grey", label="safety supervisor"
        )


@figure("spacing_error")
def spacing_error(res: SimulationResult) -> Figure:
    fig, (ax,) = _new()
    pal = _colors(res)
    for i in range(1, res.n):
        ax.plot(res.t, res.spacing_error[:, i], **_style(pal, i))
    for ev in res.collisions:
        ax.axvline(ev["t"], color="red", linestyle=":", linewidth=1.0)
    if res.collisions:
        ax.plot([], [], color="red", linestyle=":", label="collision")
    for ep in res.fallback:
        end = res.t[-1] if ep["end"] is None else ep["end"]
        ax.axvspan(ep["start"], end, color=pal.color(ep["vehicle"]), alpha=0.12, linewidth=0)
    if res.fallback:
        ax.fill_between([], [], color="grey", alpha=0.3, label="ACC fallback")
    ax.axhline(0.0, color="black", linewidth=0.6)
    _finish(ax, "spacing error e_i [m]")
    ax.set_xlabel("time t [s]")
    ax.set_title("Spacing errors e_i = gap − (h v_i + d)")
    _legend(fig, ax, pal)
    return fig


@figure("leader_input_command")
def leader_input_command(res: SimulationResult) -> Figure:
    fig, (ax,) = _new()
    ax.plot(res.t, res.leader_command, label="leader u_0", color="C0", drawstyle="steps-post")
    _finish(ax, "commanded acceleration u_0 [m/s²]")
    ax.set_xlabel("time t [s]")
    ax.set_title("Leader input command")
    _legend(fig, ax, palette([0]))
    return fig


def draw_all(res: SimulationResult) -> dict[str, Figure]:
    """Every registered figure of ``res``, by file stem (nothing is written)."""
    return {name: draw(res) for name, draw in FIGURES.items()}
