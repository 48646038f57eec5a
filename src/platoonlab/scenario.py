"""The scenario of a run: the leader's commanded acceleration u_0(t) from
``[[leader.segments]]``, and the platoon's initial state (:func:`initial_state`). Every
engine and the runtime take both from here.

u_0 is the sum of its segments, each drawn by the function registered for its ``kind`` in
:data:`SEGMENTS` (add one with :func:`segment`):

``step``        ``value`` for ``start <= t < end`` (``end`` optional) [m/s^2]
``ramp``        linear from 0 at ``start`` to ``value`` at ``end``, then ``value`` if ``hold``
``sine``        ``amplitude sin(omega (t - start) + phase)`` for ``start <= t < end``
``half-sine``   ``amplitude sin(omega (t - start))`` for ``start <= t < start + pi/omega``;
                the paper's disturbance ``A_d sin(ω0 t + π)`` for half a cycle
                (fig. ``leader_input_command``) is a half-sine with amplitude ``-A_d``
``trajectory``  a CSV file with columns ``t`` [s] and ``a`` [m/s^2] (or ``v`` [m/s], then
                differentiated), replayed from ``start`` with linear interpolation and 0
                outside its time range
``brake-to-stop`` from ``start`` on overrides everything with ``value`` until the leader's
                speed reaches 0; the leader then stays at rest. It depends on the leader's
                state, so the engine applies it (:attr:`LeaderProfile.brake_start`).
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.config import (
    BrakeToStopSegment,
    Config,
    HalfSineSegment,
    LeaderSegment,
    RampSegment,
    SineSegment,
    StepSegment,
    TrajectorySegment,
)
from platoonlab.config.leader import SEGMENT_SCHEMAS, register_segment_schema, segment_name
from platoonlab.errors import InputError

FloatArray = npt.NDArray[np.float64]
SegmentFn = Callable[[Any, FloatArray, Path], FloatArray]

SEGMENTS: dict[str, SegmentFn] = {}
"""Registry: segment kind -> ``fn(segment, t, base_dir) -> u`` on the time grid ``t``."""


def segment(
    kind: str, schema: type[LeaderSegment] | None = None
) -> Callable[[SegmentFn], SegmentFn]:
    """Decorator registering the profile of a segment kind, and with ``schema`` (a
    :class:`~platoonlab.config.LeaderSegment`: ``kind``, ``start`` and its own fields) the table
    that ``[[leader.segments]]`` entries of this kind are validated by
    (:func:`platoonlab.config.leader.register_segment_schema`).

    ``fn(segment, t, base_dir)`` gets the validated entry, the time grid ``t`` [s] and the
    config's folder, and returns the leader's commanded acceleration [m/s^2] on ``t`` (0
    where the segment is inactive; the profile is the sum of its segments). A module
    outside platoonlab registers a kind the same way, and a config names it
    ``kind = "file.py:<kind>"``.
    """

    def deco(fn: SegmentFn) -> SegmentFn:
        if schema is not None:
            register_segment_schema(kind, schema)
        elif kind not in SEGMENT_SCHEMAS:
            raise TypeError(f"segment {kind!r}: give its schema, segment({kind!r}, Schema)")
        SEGMENTS[kind] = fn
        return fn

    return deco


def _window(t: FloatArray, start: float, end: float | None) -> npt.NDArray[np.bool_]:
    # A tolerance of 1e-9 s keeps grid points that fall on a boundary on the intended side.
    on = t >= start - 1e-9
    if end is not None:
        on &= t < end - 1e-9
    return on


@segment("step")
def _step(seg: StepSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    return np.where(_window(t, seg.start, seg.end), seg.value, 0.0)


@segment("ramp")
def _ramp(seg: RampSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    frac = np.clip((t - seg.start) / (seg.end - seg.start), 0.0, None)
    out = np.where(frac <= 1.0, seg.value * frac, seg.value if seg.hold else 0.0)
    return np.where(t >= seg.start - 1e-9, out, 0.0)


@segment("sine")
def _sine(seg: SineSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    wave = seg.amplitude * np.sin(seg.omega * (t - seg.start) + seg.phase)
    return np.where(_window(t, seg.start, seg.end), wave, 0.0)


@segment("half-sine")
def _half_sine(seg: HalfSineSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    wave = seg.amplitude * np.sin(seg.omega * (t - seg.start))
    return np.where(_window(t, seg.start, seg.start + math.pi / seg.omega), wave, 0.0)


@segment("brake-to-stop")
def _brake(_seg: BrakeToStopSegment, t: FloatArray, _base_dir: Path) -> FloatArray:
    return np.zeros_like(t)  # applied by the engine, see LeaderProfile.brake_start


def read_trajectory(path: Path, column: str) -> tuple[FloatArray, FloatArray]:
    """Columns ``t`` and ``column`` of a CSV file; :class:`InputError` if unusable."""
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            rows = list(csv.DictReader(fh))
    except OSError as exc:
        raise InputError(f"{path}: cannot read trajectory: {exc.strerror}") from None
    except (UnicodeDecodeError, csv.Error) as exc:
        raise InputError(f"{path}: not a CSV file: {exc}") from None
    if not rows:
        raise InputError(f"{path}: trajectory has no data rows")
    header = set(rows[0])
    for name in ("t", column):
        if name not in header:
            raise InputError(f"{path}: trajectory needs a column {name!r}, has {sorted(header)}")
    t = np.empty(len(rows))
    x = np.empty(len(rows))
    for n, row in enumerate(rows):
        try:
            t[n] = float(row["t"])
            x[n] = float(row[column])
        except (TypeError, ValueError):
            raise InputError(
                f"{path}: line {n + 2}: t and {column} must be numbers,"
                f" got {row.get('t')!r}, {row.get(column)!r}"
            ) from None
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise InputError(f"{path}: trajectory values must be finite")
    if len(t) < 2 or np.any(np.diff(t) <= 0):
        raise InputError(f"{path}: column t must increase strictly (at least 2 rows)")
    return t, x


@segment("trajectory")
def _trajectory(seg: TrajectorySegment, t: FloatArray, base_dir: Path) -> FloatArray:
    path = Path(seg.file)
    if not path.is_absolute():
        path = base_dir / path
    tt, x = read_trajectory(path, seg.column)
    if seg.column == "v":
        x = np.gradient(x, tt)  # a = dv/dt [m/s^2]
    local = t - seg.start
    return np.interp(local, tt, x, left=0.0, right=0.0)


@dataclass(frozen=True)
class LeaderProfile:
    """The leader's command on the simulation grid.

    ``u[k]`` is u_0 at ``t_k = k dt`` [m/s^2] (held over the step), ``brake_start`` the
    time of the first brake-to-stop segment [s] (inf if none) and ``brake_value`` its
    deceleration [m/s^2].
    """

    t: FloatArray
    u: FloatArray
    brake_start: float
    brake_value: float


def leader_profile(config: Config, t: FloatArray | None = None) -> LeaderProfile:
    """Evaluate ``config.leader.segments`` on ``t`` (default: the simulation grid)."""
    if t is None:
        t = time_grid(config.sim.duration, config.sim.dt)
    u = np.zeros_like(t)
    brake_start, brake_value = math.inf, 0.0
    for seg in config.leader.segments:
        u = u + SEGMENTS[segment_name(seg.kind)](seg, t, config.base_dir)
        if isinstance(seg, BrakeToStopSegment) and seg.start < brake_start:
            brake_start, brake_value = seg.start, seg.value
    return LeaderProfile(t=t, u=u, brake_start=brake_start, brake_value=brake_value)


def time_grid(duration: float, dt: float) -> FloatArray:
    """Sample times ``0, dt, ..., duration`` [s] (``round(duration / dt)`` steps)."""
    steps = round(duration / dt)
    return np.arange(steps + 1, dtype=np.float64) * dt


def initial_state(config: Config) -> tuple[FloatArray, FloatArray]:
    """Initial positions and speeds: ``[sim.initial]``, else at rest with zero spacing error
    (gap = h v + d behind a vehicle of the given length), the leader's front at 0 m."""
    n = config.n
    init = config.sim.initial
    v = np.zeros(n) if init is None or init.speeds is None else np.array(init.speeds, float)
    if init is not None and init.positions is not None:
        return np.array(init.positions, dtype=float), v
    p = np.zeros(n)
    for i in range(1, n):
        veh = config.vehicles[i]
        p[i] = p[i - 1] - config.vehicles[i - 1].length - (veh.headway * v[i] + veh.standstill)
    return p, v
