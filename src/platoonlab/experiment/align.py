"""Put every vehicle on one clock and one time grid.

Clock offsets ``offset[i]`` are vehicle ``i``'s clock minus the leader's [s]; a stamp ``t``
of vehicle ``i`` is ``t - offset[i]`` on the reference clock. They are given in
``[experiment] clock_offsets`` or estimated (:func:`estimate_offsets`) by, in this order:

``range``
    the range sensor ties two clocks together without any model: in vehicle ``i``'s clock
    ``gap_i + x_i = x_{i-1} + const`` (``x`` the distance travelled, the recorded position
    or the integral of the speed), and the lag that makes the predecessor's own record of
    ``x_{i-1}`` match best (least variance of the difference, refined to sub-sample by a
    parabola) is ``offset[i] - offset[i-1]``;
``v2v``
    NTP-style from a pair of links ``j -> i`` and ``i -> j``: the median of
    ``received - sent`` is ``delay + offset[i] - offset[j]`` one way and
    ``delay + offset[j] - offset[i]`` the other, so half their difference is the offset
    (assumes the same delay both ways);
``none``
    no evidence: offset 0.

:func:`resample` then interpolates every signal on a uniform grid (linear for states,
zero-order hold for commands, as they act on the plant) and marks gaps in the data
longer than ``max_gap`` as missing (NaN).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from platoonlab.config import ExperimentSection
from platoonlab.errors import ConfigError, InputError
from platoonlab.experiment.tracks import (
    SIGNALS,
    CommandKind,
    FloatArray,
    Recording,
    Series,
)

STAMP_TOL = 1e-6
"""Time stamps closer than this are the same instant [s] (float64 at a 1.7e9 s epoch)."""

MAX_OFFSET = 10.0
"""Largest clock offset :func:`estimate_offsets` looks for [s]."""


@dataclass(frozen=True)
class ClockOffsets:
    """Each vehicle's clock minus the leader's [s] and how it was found."""

    offsets: FloatArray
    methods: tuple[str, ...]

    @classmethod
    def zero(cls, n: int) -> ClockOffsets:
        return cls(np.zeros(n), ("none",) * n)

    def to_dict(self) -> dict[str, object]:
        return {"offsets": [float(x) for x in self.offsets], "methods": list(self.methods)}


def _uniform(series: Series, grid: FloatArray) -> FloatArray:
    inside = (grid >= series.t[0]) & (grid <= series.t[-1])
    out = np.full(grid.shape, np.nan)
    out[inside] = np.interp(grid[inside], series.t, series.y)
    return out


def _best_lag(x: FloatArray, y_wide: FloatArray, k: int, dt: float) -> float | None:
    """The lag ``L`` [s] that makes ``x[n] - y(n + L)`` most nearly constant (least variance).

    ``y_wide[m]`` samples ``y`` at grid index ``m - k`` (``k`` samples of margin each side);
    lags ``-k .. k`` samples, refined to sub-sample by the vertex of a parabola. Lags with
    less than half of ``x`` overlapping valid ``y`` are not considered.
    """
    cost = np.full(2 * k + 1, np.inf)
    ok_x = np.isfinite(x)
    need = max(20, int(ok_x.sum()) // 2)
    for m in range(2 * k + 1):
        seg = y_wide[m : m + x.size]
        ok = ok_x & np.isfinite(seg)
        if ok.sum() >= need:
            cost[m] = float(np.var(x[ok] - seg[ok]))
    if not np.isfinite(cost).any():
        return None
    best = int(np.argmin(cost))
    shift = float(best - k)
    if 0 < best < 2 * k and np.isfinite(cost[best - 1]) and np.isfinite(cost[best + 1]):
        c0, c1, c2 = cost[best - 1], cost[best], cost[best + 1]
        denom = c0 - 2 * c1 + c2
        if denom > 0:
            shift += 0.5 * (c0 - c2) / denom
    return shift * dt


def _travel(rec: Recording, i: int, grid: FloatArray) -> FloatArray | None:
    """Distance travelled by vehicle ``i`` on ``grid`` (up to a constant) [m]: its recorded
    position, else the integral of its speed."""
    p = rec.signal(i, "p")
    if p is not None:
        return _uniform(p, grid)
    v = rec.signal(i, "v")
    if v is None:
        return None
    vv = _uniform(v, grid)
    steps = 0.5 * (vv[1:] + vv[:-1]) * np.diff(grid)
    return np.concatenate(([0.0], np.cumsum(np.nan_to_num(steps))))


def _range_offset(rec: Recording, i: int, dt: float, max_lag: float) -> float | None:
    """``offset[i] - offset[i-1]`` [s] from vehicle i's range and both travels, or None.

    In vehicle i's clock ``s``, ``gap_i(s) + x_i(s) = x_{i-1}(true time s - off_i) + c``
    (``x`` the distance travelled), and the predecessor stamped that instant
    ``s - off_i + off_{i-1}``: its record at ``s + L`` matches for ``L = off_{i-1} - off_i``.
    """
    gap = rec.signal(i, "gap")
    own = rec.signal(i, "p") or rec.signal(i, "v")
    if gap is None or own is None:
        return None
    lo, hi = max(gap.t[0], own.t[0]), min(gap.t[-1], own.t[-1])
    if hi - lo < 40 * dt:
        return None
    grid = np.arange(lo, hi, dt)
    travel_i = _travel(rec, i, grid)
    k = round(max_lag / dt)
    wide = lo + (np.arange(grid.size + 2 * k) - k) * dt
    travel_j = _travel(rec, i - 1, wide)
    if travel_i is None or travel_j is None:
        return None
    lag = _best_lag(_uniform(gap, grid) + travel_i, travel_j, k, dt)
    return None if lag is None else -lag


def _v2v_offset(rec: Recording, i: int, j: int) -> float | None:
    fwd, back = rec.links.get((j, i)), rec.links.get((i, j))
    if fwd is None or back is None or not len(fwd) or not len(back):
        return None
    d_ji = float(np.median(fwd.received - fwd.sent))  # delay + off_i - off_j
    d_ij = float(np.median(back.received - back.sent))  # delay + off_j - off_i
    return 0.5 * (d_ji - d_ij)  # off_i - off_j


def estimate_offsets(
    rec: Recording, rate: float = 50.0, max_offset: float = MAX_OFFSET
) -> ClockOffsets:
    """Each vehicle's clock offset against the leader's (see the module docstring)."""
    n = rec.n
    off = np.zeros(n)
    methods = ["reference"] + ["none"] * (n - 1)
    dt = 1.0 / rate
    for i in range(1, n):
        rel = _range_offset(rec, i, dt, max_offset)
        if rel is not None:
            off[i] = off[i - 1] + rel
            methods[i] = "range"
            continue
        found = False
        for j in range(i):
            rel = _v2v_offset(rec, i, j)
            if rel is not None:
                off[i] = off[j] + rel
                methods[i] = "v2v"
                found = True
                break
        if not found:
            off[i] = 0.0
    return ClockOffsets(off, tuple(methods))


@dataclass(frozen=True)
class Aligned:
    """Every vehicle's signals on one uniform grid ``t`` [s] (reference clock), NaN = missing.

    Arrays are shaped (T, N); ``u`` is the command as recorded (``command_kind``);
    ``derived`` names the signals that were not recorded but computed (``"a": [1, 2]``).
    """

    t: FloatArray
    p: FloatArray
    v: FloatArray
    a: FloatArray
    u: FloatArray
    gap: FloatArray
    command_kind: CommandKind
    offsets: ClockOffsets
    derived: dict[str, list[int]] = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.v.shape[1])

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


def _hold(series: Series, grid: FloatArray) -> FloatArray:
    """Zero-order hold: the newest sample at or before each grid time."""
    k = np.searchsorted(series.t, grid, side="right") - 1
    out = np.where(k >= 0, series.y[np.clip(k, 0, None)], np.nan)
    out[grid > series.t[-1] + _period(series)] = np.nan
    return out


def _period(series: Series) -> float:
    return float(np.median(np.diff(series.t))) if len(series) > 1 else 0.0


def _mask_gaps(series: Series, grid: FloatArray, values: FloatArray, max_gap: float) -> None:
    """NaN where the grid time falls in a hole of the data longer than ``max_gap`` [s]."""
    if len(series) < 2:
        return
    holes = np.flatnonzero(np.diff(series.t) > max_gap)
    for k in holes:  # a grid time within STAMP_TOL of a sample is at that sample
        values[(grid > series.t[k] + STAMP_TOL) & (grid < series.t[k + 1] - STAMP_TOL)] = np.nan


def resample(
    rec: Recording,
    rate: float,
    offsets: ClockOffsets | None = None,
    max_gap: float = 0.5,
    lengths: FloatArray | None = None,
) -> Aligned:
    """``rec`` on one clock and a grid of ``rate`` [Hz] over the span all speeds cover.

    Missing accelerations are the derivative of the speed, missing positions the integral
    of the speed (the leader from 0, a follower from its predecessor minus the first
    range reading and the predecessor's length ``lengths`` [m], else 0).
    """
    offs = offsets if offsets is not None else ClockOffsets.zero(rec.n)
    shifted = rec.shifted(offs.offsets)
    spans = []
    for i in range(rec.n):
        s = shifted.signal(i, "v") or shifted.signal(i, "p")
        if s is None:
            raise InputError(f"{rec.source or 'recording'}: vehicle {i} has no speed or position")
        spans.append((s.t[0], s.t[-1]))
    t0, t1 = max(s[0] for s in spans), min(s[1] for s in spans)
    if t1 - t0 < 10.0 / rate:
        raise InputError(
            f"{rec.source or 'recording'}: the vehicles' records do not overlap in time"
            f" (common span {max(t1 - t0, 0.0):.3g} s); clock offsets wrong?"
        )
    grid = t0 + np.arange(int(np.floor((t1 - t0) * rate)) + 1) / rate
    out = {name: np.full((grid.size, rec.n), np.nan) for name in SIGNALS}
    derived: dict[str, list[int]] = {}
    for i in range(rec.n):
        for name in SIGNALS:
            s = shifted.signal(i, name)
            if s is None:
                continue
            col = _hold(s, grid) if name == "u" else _uniform(s, grid)
            _mask_gaps(s, grid, col, max(max_gap, 3 * _period(s)))
            out[name][:, i] = col
    dt = 1.0 / rate
    for i in range(rec.n):
        if shifted.signal(i, "v") is None:
            out["v"][:, i] = np.gradient(out["p"][:, i], dt)
            derived.setdefault("v", []).append(i)
        if shifted.signal(i, "a") is None:
            out["a"][:, i] = smooth_derivative(out["v"][:, i], dt)
            derived.setdefault("a", []).append(i)
        if shifted.signal(i, "p") is None:
            v = np.nan_to_num(out["v"][:, i])
            integral = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
            start = 0.0
            if i > 0:
                g0 = out["gap"][0, i]
                length = float(lengths[i - 1]) if lengths is not None else 0.0
                start = out["p"][0, i - 1] - (g0 if np.isfinite(g0) else 0.0) - length
            out["p"][:, i] = start + integral
            derived.setdefault("p", []).append(i)
    return Aligned(
        t=grid,
        p=out["p"],
        v=out["v"],
        a=out["a"],
        u=out["u"],
        gap=out["gap"],
        command_kind=rec.command_kind,
        offsets=offs,
        derived=derived,
    )


def smooth_derivative(y: FloatArray, dt: float, window: float = 0.2) -> FloatArray:
    """Derivative by a centred difference over ``window`` [s] (noise-robust, no phase lag)."""
    w = max(1, round(0.5 * window / dt))
    out = np.full(y.shape, np.nan)
    if y.size > 2 * w:
        out[w:-w] = (y[2 * w :] - y[: -2 * w]) / (2 * w * dt)
        out[:w] = out[w]
        out[-w:] = out[-w - 1]
    return out


def clock_offsets(
    rec: Recording, given: tuple[float, ...] | str | None, rate: float = 50.0
) -> ClockOffsets:
    """The offsets ``[experiment] clock_offsets`` asks for: None (all 0), given, or estimated."""
    if given is None:
        return ClockOffsets.zero(rec.n)
    if given == "estimate":
        return estimate_offsets(rec, rate)
    values = tuple(float(x) for x in given)
    if len(values) != rec.n:
        raise ConfigError(
            f"experiment.clock_offsets: needs {rec.n} values (one per vehicle), got {len(values)}"
        )
    return ClockOffsets(np.array(values), ("given",) * rec.n)


def align(
    rec: Recording,
    section: ExperimentSection,
    lengths: FloatArray | None = None,
    estimate: bool = False,
) -> Aligned:
    """``rec`` on one clock (per ``section.clock_offsets``, or estimated when ``estimate``)
    resampled at ``section.rate`` [Hz]."""
    given = "estimate" if estimate else section.clock_offsets
    return resample(rec, section.rate, clock_offsets(rec, given, section.rate), lengths=lengths)
