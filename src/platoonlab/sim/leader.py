"""The leader's command given as an object instead of ``[[leader.segments]]``.

``simulate(config, leader=profile)`` (and ``run_batch(configs, leaders=...)``) drive the
leader with ``profile`` and do not evaluate the config's segments at all (their files are
not read). Anything with the four attributes of :class:`LeaderInput` will do, in
particular a :class:`platoonlab.scenario.LeaderProfile`:

``t``            the simulation grid ``0, dt, ..., duration`` [s] of the config
                 (:func:`platoonlab.scenario.time_grid`), ``round(duration / dt) + 1`` samples
``u``            u_0 at each ``t_k`` [m/s^2], held over the step (zero-order hold), as the
                 segments' profile is
``brake_start``  when a brake-to-stop begins [s] (``inf``: never); from then on the engine
                 commands ``brake_value`` until the leader is at rest, then holds it there
``brake_value``  that deceleration [m/s^2], < 0 (ignored when ``brake_start`` is ``inf``)

:func:`checked` validates such an object once, at the boundary, against the config it
drives: a wrong length, a grid that is not the config's, or a non-finite value is one
:class:`~platoonlab.errors.InputError` line naming the attribute.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np
import numpy.typing as npt

from platoonlab import bounds
from platoonlab.config import Config
from platoonlab.errors import InputError
from platoonlab.scenario import LeaderProfile, time_grid

F = npt.NDArray[np.float64]

GRID_TOL = 1e-9
"""Largest |t_k - k dt| accepted as the same grid point, relative to max(1 s, duration)."""


class LeaderInput(Protocol):
    """What the engine needs of a leader: u_0 on the simulation grid and the brake-to-stop
    (see the module docstring for units)."""

    @property
    def t(self) -> npt.ArrayLike: ...

    @property
    def u(self) -> npt.ArrayLike: ...

    @property
    def brake_start(self) -> float: ...

    @property
    def brake_value(self) -> float: ...


def checked(leader: LeaderInput, config: Config, where: str = "leader") -> LeaderProfile:
    """``leader`` validated against ``config``'s simulation grid, as a
    :class:`~platoonlab.scenario.LeaderProfile` of its own float64 arrays (the caller may
    change its arrays afterwards); ``where`` prefixes every error message."""
    grid = time_grid(config.sim.duration, config.sim.dt)
    t = _vector(leader, "t", where)
    u = _vector(leader, "u", where)
    grid_text = (
        f"the simulation grid has {grid.size} (0, sim.dt, ..., sim.duration with"
        f" sim.dt = {config.sim.dt:g} s, sim.duration = {config.sim.duration:g} s)"
    )
    for name, arr in (("t", t), ("u", u)):
        if arr.size != grid.size:
            raise InputError(f"{where}.{name}: {arr.size} samples, {grid_text}")
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            k = int(bad[0])
            raise InputError(f"{where}.{name}: must be finite, {name}[{k}] = {arr[k]}")
    off = np.abs(t - grid)
    k = int(np.argmax(off))
    if off[k] > GRID_TOL * max(1.0, config.sim.duration):
        raise InputError(
            f"{where}.t: t[{k}] = {t[k]:.9g} s, the simulation grid's is {grid[k]:.9g} s"
            f" ({k} x sim.dt = {config.sim.dt:g} s)"
        )
    brake_start = _number(leader, "brake_start", where)
    brake_value = _number(leader, "brake_value", where)
    if math.isnan(brake_start) or brake_start < 0:
        raise InputError(f"{where}.brake_start: must be a time >= 0 [s] or inf, got {brake_start}")
    if math.isinf(brake_start):
        brake_value = 0.0
    elif not -bounds.ACCEL_MAX <= brake_value < 0:
        raise InputError(
            f"{where}.brake_value: must be a deceleration in [{-bounds.ACCEL_MAX:g}, 0)"
            f" [m/s^2], got {brake_value}"
        )
    return LeaderProfile(t=grid, u=u, brake_start=brake_start, brake_value=brake_value)


def _vector(leader: LeaderInput, name: str, where: str) -> F:
    """Attribute ``name`` of ``leader`` as a new 1-D float64 array."""
    try:
        value = getattr(leader, name)
    except AttributeError:
        raise InputError(
            f"{where}: has no {name!r} (a leader needs t, u, brake_start and brake_value;"
            " see platoonlab.sim.leader)"
        ) from None
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{where}.{name}: must be an array of numbers") from None
    if arr.ndim != 1:
        raise InputError(f"{where}.{name}: must be one-dimensional, has shape {arr.shape}")
    return arr


def _number(leader: LeaderInput, name: str, where: str) -> float:
    try:
        value = getattr(leader, name)
    except AttributeError:
        raise InputError(
            f"{where}: has no {name!r} (a leader needs t, u, brake_start and brake_value;"
            " see platoonlab.sim.leader)"
        ) from None
    if isinstance(value, bool):
        raise InputError(f"{where}.{name}: must be a number, got {value!r}")
    try:
        return float(value)
    except (TypeError, ValueError):
        raise InputError(f"{where}.{name}: must be a number, got {value!r}") from None
