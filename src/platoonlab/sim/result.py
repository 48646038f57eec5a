"""The result of one simulation: trajectories, events and metrics, with its config."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.modes import VehicleMode
from platoonlab.redact import redact
from platoonlab.sim import metrics as mx

if TYPE_CHECKING:
    import pandas as pd
    from matplotlib.figure import Figure

    from platoonlab.maneuver.traffic import TrafficTrace

F = npt.NDArray[np.float64]

MODE_NAMES = {int(m): m.label for m in VehicleMode}
"""Codes of :attr:`SimulationResult.mode` -> names: :class:`~platoonlab.modes.VehicleMode`,
the codes bags and the runtime use. A simulated run holds ``leader`` (vehicle 0), ``cacc``,
``acc`` (the ``[fallback]`` law) and ``stopped`` (a follower held at rest)."""


@dataclass(frozen=True)
class SimulationResult:
    """One simulated run, SI units.

    ``t`` (T,) [s]; ``p, v, a, u`` (T, N) position of the front bumper [m], speed [m/s],
    acceleration [m/s^2] and the command the plant received over ``[t_k, t_{k+1})``
    [m/s^2]; ``gap`` and ``spacing_error`` (T, N) [m], NaN for the leader; ``mode`` (T, N)
    :class:`~platoonlab.modes.VehicleMode` codes (:data:`MODE_NAMES`; the same codes as a
    bag's for the same situation); ``collisions`` every onset of gap <= 0 as
    ``{t, vehicle, predecessor, gap}``; ``fallback`` the episodes ``{vehicle, start, end}``
    in the fallback controller; ``stopped_early`` true when a collision ended the run before
    ``sim.duration`` (then T is shorter); ``vehicle_metrics`` per vehicle (see
    :mod:`platoonlab.sim.metrics`). With the safety supervisor on (``[safety]``,
    :mod:`platoonlab.step.safety`): ``safety_departure`` (T, N) its u_nominal - u held over
    each sample [m/s^2] (0: it let the law through), and ``interventions`` its episodes
    ``{vehicle, start, duration, max_departure}``; None and ``[]`` when it is off. With
    the gap check on (``[gap_check]``, :mod:`platoonlab.step.gapcheck`): ``detections``
    its events ``{vehicle, condemned, test, detected, kind, onset, delay}`` (a source
    condemned or a safe stop, matched to the injected ``[[faults]]``); None when it is off.
    With ``[[maneuvers]]`` (:mod:`platoonlab.sim.stepped`): ``lanes`` (T, N) each slot's lane
    (0 the platoon's, 1 the adjacent), ``gap`` and ``spacing_error`` lane-aware (to the
    nearest vehicle ahead in the own lane, an intruder included; NaN with none),
    ``maneuver_events`` every protocol message ``{t, maneuver, kind, code, sender,
    receiver, value}`` (:mod:`platoonlab.maneuver.protocol`), ``traffic`` the intruders'
    traces; None, ``[]`` and None without maneuvers.
    """

    config: Config
    t: F
    p: F
    v: F
    a: F
    u: F
    gap: F
    spacing_error: F
    mode: npt.NDArray[np.int8]
    collisions: list[dict[str, Any]]
    fallback: list[dict[str, Any]]
    stopped_early: bool
    vehicle_metrics: list[dict[str, Any]] = field(repr=False)
    safety_departure: F | None = field(default=None, repr=False)
    interventions: list[dict[str, Any]] = field(default_factory=list)
    detections: list[dict[str, Any]] | None = None
    lanes: npt.NDArray[np.int8] | None = field(default=None, repr=False)
    maneuver_events: list[dict[str, Any]] = field(default_factory=list)
    traffic: TrafficTrace | None = field(default=None, repr=False)

    @property
    def n(self) -> int:
        """Number of vehicles, leader included."""
        return int(self.p.shape[1])

    @property
    def fallback_episodes(self) -> list[dict[str, Any]]:
        """The fallback episodes ``{vehicle, start, end}`` (same as :attr:`fallback`)."""
        return self.fallback

    @property
    def leader_command(self) -> F:
        """The leader's command u_0 as applied [m/s^2] (fig. ``leader_input_command``)."""
        return self.u[:, 0]

    def to_frame(self) -> pd.DataFrame:
        """Long form: one row per sample and vehicle, columns ``t, vehicle, p, v, a, u, gap,
        spacing_error, mode`` (gap and spacing_error NaN for the leader), and ``lane`` in a
        maneuver run."""
        import pandas as pd

        steps, n = self.p.shape
        return pd.DataFrame(
            {
                "t": np.repeat(self.t, n),
                "vehicle": np.tile(np.arange(n, dtype=np.int64), steps),
                "p": self.p.ravel(),
                "v": self.v.ravel(),
                "a": self.a.ravel(),
                "u": self.u.ravel(),
                "gap": self.gap.ravel(),
                "spacing_error": self.spacing_error.ravel(),
                "mode": self.mode.ravel().astype(np.int64),
                **({"lane": self.lanes.ravel().astype(np.int64)} if self.lanes is not None else {}),
            }
        )

    def traffic_frame(self) -> pd.DataFrame:
        """The intruders in long form: ``t, intruder, p, v, lane`` (rows where it is on the
        road); empty without intruders."""
        import pandas as pd

        tr = self.traffic
        if tr is None:
            return pd.DataFrame({"t": [], "intruder": [], "p": [], "v": [], "lane": []})
        steps, k = tr.p.shape
        frame = pd.DataFrame(
            {
                "t": np.repeat(self.t, k),
                "intruder": np.tile(np.arange(k, dtype=np.int64), steps),
                "p": tr.p.ravel(),
                "v": tr.v.ravel(),
                "lane": tr.lane.ravel().astype(np.int64),
            }
        )
        return frame[frame["lane"] >= 0].reset_index(drop=True)

    def amplification(self) -> dict[str, list[float | None]]:
        """String amplification ||e_i|| / ||e_{i-1}|| for i = 2..N-1, in L2 and L∞."""
        l2 = np.array([m.get("l2_spacing_error", 0.0) for m in self.vehicle_metrics])
        linf = np.array([m.get("max_abs_spacing_error", 0.0) for m in self.vehicle_metrics])
        return {"l2": mx.amplification(l2), "linf": mx.amplification(linf)}

    def summary(self) -> dict[str, Any]:
        """JSON-serialisable summary: per-vehicle metrics, string amplification, events and
        the config as parsed."""
        return {
            "vehicles": self.vehicle_metrics,
            "string_amplification": self.amplification(),
            "collisions": self.collisions,
            "fallback_episodes": self.fallback,
            "stopped_early": self.stopped_early,
            **({"interventions": self.interventions} if self.safety_departure is not None else {}),
            **({"detections": self.detections} if self.detections is not None else {}),
            **(
                {"maneuver_events": self.maneuver_events, **self.maneuver_summary()}
                if self.lanes is not None
                else {}
            ),
            "duration": float(self.t[-1]),
            "config": redact(self.config.to_dict()),
        }

    def maneuver_summary(self) -> dict[str, Any]:
        """The maneuvers' outcome: per maneuver whether it completed (DONE) and when, and
        the intruders; ``{}`` without maneuvers."""
        if self.lanes is None:
            return {}
        from platoonlab.maneuver.report import outcome

        out: dict[str, Any] = {"maneuvers": outcome(self)}
        if self.traffic is not None:
            out["traffic"] = self.traffic.to_dict()
        return out

    def plot(self) -> dict[str, Figure]:
        """The paper's figures by file stem (``states``, ``spacing_error``, ...; and
        ``maneuvers`` for a maneuver run, :mod:`platoonlab.plot.maneuvers`); nothing is
        written: ``platoonlab.plot.save(result.plot(), folder)`` writes the PNG files."""
        from platoonlab.plot.sim import draw_all

        figures = draw_all(self)
        if self.lanes is not None:
            from platoonlab.plot.maneuvers import maneuver_figure

            figures["maneuvers"] = maneuver_figure(self)
        return figures
