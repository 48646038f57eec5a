"""Compare a recorded run with the simulation of the same config (``platoonlab compare``).

The recorded leader's motion is replayed into the simulator as the leader's command,
held between samples and given to the simulator as an object in place of the config's
segments (:class:`HeldCommand`, :mod:`platoonlab.sim.leader`; no file is written): its
recorded command u_0 when there is one (the derivative of a speed set-point for a
velocity-commanded robot), otherwise the command that reproduces its measured
acceleration through its own lag, ``u_0 = tau a_0' + a_0`` (eq. ``vehicel_model``).
``platoonlab identify -o`` writes the same table as the ``trajectory`` segment of the
identified config. The followers start where the experiment's did (positions from
the first range readings when recorded, speeds as measured) and run the config's own
controller, topology and communication model. Both runs are then on the experiment's
grid, and per vehicle the RMSE and the peak of the difference of position relative to the
leader [m], speed [m/s], acceleration [m/s^2] and spacing error [m] are reported
(the paper's fig. ``two_pf_states`` and ``two_pf_spacing_error``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.config import Config
from platoonlab.errors import AnalysisError, InputError
from platoonlab.experiment.align import Aligned, smooth_derivative
from platoonlab.experiment.stability import EmpiricalRatios, spacing_ratios
from platoonlab.experiment.tracks import FloatArray
from platoonlab.model.lag import zoh_coefficients
from platoonlab.scenario import LeaderProfile, time_grid

if TYPE_CHECKING:
    from matplotlib.figure import Figure

QUANTITIES = {
    "position": "m",
    "speed": "m/s",
    "acceleration": "m/s^2",
    "spacing_error": "m",
}
"""Compared quantities and their units (position is relative to the leader)."""

DERIVED = {
    "p": "position (integral of the speed)",
    "v": "speed (derivative of the position)",
    "a": "acceleration (derivative of the speed)",
}
"""How a signal that was not recorded is derived (experiment.align.resample)."""

HOLD_EPS = 1e-6
"""Width of the step between held command samples in the leader's table [s]
(:class:`HeldCommand`)."""


@dataclass(frozen=True)
class Trajectories:
    """One run on the comparison grid ``t`` [s from the start]: arrays (T, N).

    ``position`` is ``p_i - p_0`` [m] (the leader's own column is its travel from the
    start), ``spacing_error`` NaN for the leader.
    """

    t: FloatArray
    position: FloatArray
    speed: FloatArray
    acceleration: FloatArray
    spacing_error: FloatArray
    gap: FloatArray

    def get(self, name: str) -> FloatArray:
        arr: FloatArray = getattr(self, name)
        return arr


@dataclass(frozen=True)
class VehicleComparison:
    """RMSE and peak |difference| (simulation - experiment) of each quantity of a vehicle."""

    vehicle: int
    rmse: dict[str, float]
    peak: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        return {"vehicle": self.vehicle, "rmse": self.rmse, "peak": self.peak}


@dataclass(frozen=True)
class Comparison:
    """Experiment against simulation: metrics per vehicle and both trajectories."""

    experiment: Trajectories
    simulation: Trajectories
    vehicles: tuple[VehicleComparison, ...]
    leader_source: str  # how the leader was replayed
    offsets: list[float]
    offset_methods: list[str]
    source: str = ""
    notes: tuple[str, ...] = field(default=())
    empirical: EmpiricalRatios | None = None  # |E_i/E_{i-1}| of the experiment
    analytic_omega: FloatArray | None = None  # [rad/s]
    analytic_ratio: FloatArray | None = None  # |E_{m+2}/E_{m+1}|(jω), columns m

    def to_dict(self) -> dict[str, Any]:
        string: dict[str, Any] | None = None
        if self.empirical is not None:
            emp = self.empirical.to_dict()
            string = {
                "pairs": [f"E{m + 2}/E{m + 1}" for m in range(self.empirical.ratio.shape[1])],
                "empirical_peak": emp["peak_trusted"],
                "empirical": {k: emp[k] for k in ("omega", "ratio", "coherence")},
            }
            if self.analytic_ratio is not None and self.analytic_omega is not None:
                string["analytic_peak"] = [float(x) for x in np.max(self.analytic_ratio, axis=0)]
                string["analytic"] = {
                    "omega": self.analytic_omega.tolist(),
                    "ratio": self.analytic_ratio.T.tolist(),
                }
        return {
            "source": self.source,
            "duration": float(self.experiment.t[-1]),
            "samples": int(self.experiment.t.size),
            "leader_replayed_from": self.leader_source,
            "clock_offsets": self.offsets,
            "clock_offset_methods": self.offset_methods,
            "units": QUANTITIES,
            "vehicles": [v.to_dict() for v in self.vehicles],
            "string_stability": string,
            "notes": list(self.notes),
        }

    def plot(self) -> dict[str, Figure]:
        """The comparison's figures by file stem (side by side and overlaid states and
        spacing errors, and the empirical string stability when it could be estimated;
        :mod:`platoonlab.plot.experiment`). Nothing is written:
        ``platoonlab.plot.save(comparison.plot(), folder)`` writes the PNG files."""
        from platoonlab.plot.experiment import draw_all

        return draw_all(self)

    def __str__(self) -> str:
        heads = {
            "position": "position [m]",
            "speed": "speed [m/s]",
            "acceleration": "accel. [m/s^2]",
            "spacing_error": "spacing err. [m]",
        }
        lines = [
            f"experiment {self.source} against simulation ({self.experiment.t[-1]:.1f} s;"
            f" leader replayed from {self.leader_source})",
            "vehicle" + "".join(f"  {heads[q]:<19s}" for q in QUANTITIES),
            "       " + "  rmse      peak     " * len(QUANTITIES),
        ]
        for vc in self.vehicles:
            cells = "".join(f"  {_num(vc.rmse[q]):<9s} {_num(vc.peak[q]):<9s}" for q in QUANTITIES)
            lines.append(f"{vc.vehicle:7d}{cells}")
        lines.extend(f"note: {x}" for x in self.notes)
        return "\n".join(lines)


def _num(x: float) -> str:
    return "–" if not math.isfinite(x) else f"{x:.3g}"


# --------------------------------------------------------------------------- experiment
def experiment_trajectories(
    aligned: Aligned, config: Config, range_offset: float = 0.0
) -> Trajectories:
    """The experiment on its grid, positions in one frame (from the ranges when recorded)."""
    length = np.array([v.length for v in config.vehicles])
    h = np.array([v.headway for v in config.vehicles])
    d = np.array([v.standstill for v in config.vehicles])
    gap = aligned.gap - range_offset
    p0 = initial_positions(aligned, length, range_offset)
    p = aligned.p - _first_finite(aligned.p) + p0
    measured = np.isfinite(gap)
    from_pos = np.full_like(gap, np.nan)
    from_pos[:, 1:] = p[:, :-1] - p[:, 1:] - length[:-1]
    gap = np.where(measured, gap, from_pos)
    gap[:, 0] = np.nan
    err = gap - (h * aligned.v + d)
    rel = p - p[:, :1]
    rel[:, 0] = p[:, 0] - p0[0]
    return Trajectories(aligned.t - aligned.t[0], rel, aligned.v, aligned.a, err, gap)


def _first_finite(x: FloatArray, window: int = 25) -> FloatArray:
    """Each column's value at its first sample, robust to noise: the straight line fitted
    through its first ``window`` finite samples, evaluated there (0 if none)."""
    out = np.zeros(x.shape[1])
    for i in range(x.shape[1]):
        ok = np.flatnonzero(np.isfinite(x[:, i]))[:window]
        if ok.size >= 3:
            _slope, icpt = np.polyfit(ok - ok[0], x[ok, i], 1)
            out[i] = icpt
        elif ok.size:
            out[i] = x[ok[0], i]
    return out


def initial_positions(aligned: Aligned, length: FloatArray, range_offset: float) -> FloatArray:
    """Front-bumper positions at the first sample [m]: the leader at its recorded position,
    each follower its first range reading behind its predecessor (else as recorded)."""
    p0 = _first_finite(aligned.p)
    g0 = _first_finite(aligned.gap)
    for i in range(1, aligned.n):
        if np.isfinite(aligned.gap[:, i]).any():
            p0[i] = p0[i - 1] - (g0[i] - range_offset) - length[i - 1]
    return p0


# --------------------------------------------------------------------------- replay
def _filled(x: FloatArray) -> FloatArray | None:
    """``x`` with missing samples held from the previous one (leading ones from the first);
    None when more than half is missing."""
    ok = np.isfinite(x)
    if ok.sum() < max(2, x.size // 2):
        return None
    idx = np.where(ok, np.arange(x.size), 0)
    np.maximum.accumulate(idx, out=idx)
    out = x[idx]
    out[: int(np.argmax(ok))] = x[int(np.argmax(ok))]
    return out


def leader_command(aligned: Aligned, tau: float) -> tuple[FloatArray, str]:
    """The leader's command u_0 [m/s^2] on the grid and where it came from (gaps held)."""
    u = _filled(aligned.u[:, 0])
    if u is not None:
        if aligned.command_kind == "acceleration":
            return u, "its recorded command"
        return smooth_derivative(u, aligned.dt), "the derivative of its speed set-point"
    a = _filled(aligned.a[:, 0])
    if a is None:
        raise InputError("the leader's command and acceleration are both mostly missing")
    a_dot = smooth_derivative(a, aligned.dt)
    return tau * a_dot + a, "its measured acceleration through its lag (tau a' + a)"


def leader_initial_speed(aligned: Aligned, u0: FloatArray, tau: float) -> float:
    """The leader's initial speed [m/s] that best explains its whole recorded speed.

    The leader runs open loop, so an error in its initial speed grows linearly in its
    position; with the lag (eq. ``vehicel_model``, exact ZOH) driven by the replayed
    command from rest, the measured speed is ``v0 + V(t)`` and ``v0`` is the mean of the
    difference (least squares), not one noisy first sample.
    """
    c = zoh_coefficients(np.array([tau]), aligned.dt)
    a = np.zeros(u0.size)
    for k in range(u0.size - 1):
        a[k + 1] = c.a_a[0] * a[k] + c.a_u[0] * u0[k]
    dv = c.v_a[0] * a + c.v_u[0] * u0
    free = np.concatenate(([0.0], np.cumsum(dv[:-1])))
    diff = aligned.v[:, 0] - free
    ok = np.isfinite(diff)
    return float(np.mean(diff[ok])) if ok.any() else 0.0


@dataclass(frozen=True)
class HeldCommand:
    """The leader's recorded command u_0 as a table for linear interpolation that holds each
    sample until the next (zero-order hold): rows at each sample ``t_k`` and just before
    the next, ``t_{k+1} - HOLD_EPS``, both with ``u_k``; the last sample is held for one
    sample period. ``t`` [s from the first sample], ``u`` [m/s^2].

    The same table is the ``trajectory`` segment's CSV (:meth:`csv`, written by
    ``platoonlab identify``) and the leader object compare simulates with
    (:meth:`profile`); both give the simulator the same u_0 to the last bit.
    """

    t: FloatArray
    u: FloatArray

    @classmethod
    def of(cls, aligned: Aligned, u0: FloatArray) -> HeldCommand:
        """The table of the command ``u0`` on the grid of ``aligned``."""
        t = aligned.t - aligned.t[0]
        ends = np.append(t[1:] - HOLD_EPS, t[-1] + aligned.dt)
        return cls(np.column_stack((t, ends)).ravel(), np.repeat(u0, 2))

    def csv(self) -> str:
        """CSV text, columns ``t`` [s] and ``a`` [m/s^2], for a ``trajectory`` segment. Each
        number is written with the digits that read back as the same float, so the segment
        evaluates to the same u_0 as :meth:`profile`."""
        rows = "".join(
            f"{float(ti)!r},{float(ui)!r}\n" for ti, ui in zip(self.t, self.u, strict=True)
        )
        return "t,a\n" + rows

    def profile(self, t: FloatArray) -> LeaderProfile:
        """The leader profile on the simulation grid ``t`` [s], as the ``trajectory``
        segment of :meth:`csv` evaluates it (:mod:`platoonlab.scenario`: linear
        interpolation, 0 outside the table), without a brake-to-stop."""
        u = np.interp(t, self.t, self.u, left=0.0, right=0.0)
        return LeaderProfile(t=t, u=u, brake_start=math.inf, brake_value=0.0)


@dataclass(frozen=True)
class Replay:
    """How to replay a recording in the simulator: dotted config updates (duration, dt,
    initial state and the leader segments), the leader's held command and how it was
    obtained."""

    updates: dict[str, Any]
    command: HeldCommand
    source: str

    @property
    def csv(self) -> str:
        """The leader's CSV text (:meth:`HeldCommand.csv`)."""
        return self.command.csv()


def replay(config: Config, aligned: Aligned, leader_file: str | None = None) -> Replay:
    """The :class:`Replay` of ``aligned`` for ``config`` (module docstring).

    With ``leader_file`` the updates make the leader a ``trajectory`` segment reading that
    file (which the caller writes from :attr:`Replay.csv`: ``platoonlab identify`` does);
    without, they clear the segments and the leader is given to the simulator as an
    object (:meth:`HeldCommand.profile`), as :func:`simulate_replay` does.
    """
    tau0 = config.vehicles[0].tau
    u0, how = leader_command(aligned, tau0)
    length = np.array([v.length for v in config.vehicles])
    p0 = initial_positions(aligned, length, config.experiment.range_offset)
    v0 = _first_finite(aligned.v)
    v0[0] = leader_initial_speed(aligned, u0, tau0)
    p0 = p0 - p0[0]
    # The simulator's order check needs strictly decreasing positions.
    for i in range(1, p0.size):
        p0[i] = min(p0[i], p0[i - 1] - 1e-6)
    duration = float(aligned.t[-1] - aligned.t[0])
    segments = (
        [] if leader_file is None else [{"kind": "trajectory", "file": leader_file, "column": "a"}]
    )
    updates: dict[str, Any] = {
        "leader.segments": segments,
        "sim.duration": duration,
        "sim.dt": min(config.sim.dt, duration),
        "sim.stop_on_collision": False,
        "sim.initial": {"positions": [float(x) for x in p0], "speeds": [float(x) for x in v0]},
    }
    return Replay(updates, HeldCommand.of(aligned, u0), how)


def simulate_replay(config: Config, aligned: Aligned) -> tuple[Trajectories, str]:
    """Simulate the replay (the recorded leader given to the simulator as an object, no
    file written) and put it on the experiment's grid."""
    from platoonlab.sim import simulate

    plan = replay(config, aligned)
    cfg = config.replace(plan.updates)
    res = simulate(cfg, leader=plan.command.profile(time_grid(cfg.sim.duration, cfg.sim.dt)))
    t = aligned.t - aligned.t[0]

    def on_grid(x: FloatArray) -> FloatArray:
        return np.column_stack([np.interp(t, res.t, x[:, i]) for i in range(x.shape[1])])

    p = on_grid(res.p)
    rel = p - p[:, :1]
    rel[:, 0] = p[:, 0] - p[0, 0]
    err = on_grid(np.nan_to_num(res.spacing_error))
    err[:, 0] = np.nan
    gap = on_grid(np.nan_to_num(res.gap))
    gap[:, 0] = np.nan
    return Trajectories(t, rel, on_grid(res.v), on_grid(res.a), err, gap), plan.source


# --------------------------------------------------------------------------- metrics
def metrics(exp: Trajectories, sim: Trajectories) -> tuple[VehicleComparison, ...]:
    """RMSE and peak |sim - exp| per vehicle and quantity (NaN samples skipped)."""
    out = []
    for i in range(exp.position.shape[1]):
        rmse, peak = {}, {}
        for q in QUANTITIES:
            diff = sim.get(q)[:, i] - exp.get(q)[:, i]
            diff = diff[np.isfinite(diff)]
            rmse[q] = float(np.sqrt(np.mean(diff**2))) if diff.size else float("nan")
            peak[q] = float(np.max(np.abs(diff))) if diff.size else float("nan")
        out.append(VehicleComparison(i, rmse, peak))
    return tuple(out)


def compare(config: Config, aligned: Aligned, source: str = "") -> Comparison:
    """Compare the aligned recording with the simulation of ``config`` (module docstring)."""
    if aligned.n != config.n:
        raise InputError(
            f"{source or 'recording'}: has {aligned.n} vehicles, the config {config.n}"
        )
    exp = experiment_trajectories(aligned, config, config.experiment.range_offset)
    sim, how = simulate_replay(config, aligned)
    notes = [
        f"{DERIVED[name]} of vehicle(s) {', '.join(map(str, idx))}: not recorded, derived"
        for name, idx in sorted(aligned.derived.items())
    ]
    empirical = spacing_ratios(exp.spacing_error, aligned.dt) if config.n >= 3 else None
    omega: FloatArray | None = None
    analytic: FloatArray | None = None
    if empirical is not None and empirical.omega.size:
        from platoonlab.analysis.interconnection import frequency_response

        omega = np.geomspace(max(empirical.omega[0], 1e-3), empirical.omega[-1], 400)
        try:
            analytic = np.abs(frequency_response(config, omega).spacing_ratio)
        except AnalysisError as exc:
            notes.append(f"no analytic string-stability curve: {exc}")
            omega = None
    return Comparison(
        exp,
        sim,
        metrics(exp, sim),
        how,
        [float(x) for x in aligned.offsets.offsets],
        list(aligned.offsets.methods),
        source,
        tuple(notes),
        empirical,
        omega,
        analytic,
    )
