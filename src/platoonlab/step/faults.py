"""Injected sensor faults (``[[faults]]``): the stage every engine's sensors go through.

A run's faults are packed once (:func:`pack`) into rows ``(kind, vehicle, start, end,
size)``; a row of kind 0 is padding (runs of a batch may have different numbers of faults).
The kinds are a table (:data:`KINDS`, the config's ``FAULT_KINDS`` order, codes 1..5), each
with the source it corrupts and what its size is:

- ``stuck`` (radar): the reading freezes at its value at the first tick of the fault;
- ``dropout`` (radar): no reading (NaN);
- ``bias`` (radar): ``+ size`` [m];
- ``noise`` (radar): ``+ size * n``, ``n`` a standard normal draw of the run's
  counter-based generator (stream :data:`NOISE_STREAM`, per vehicle and step);
- ``spoof`` (V2V): the predecessor's broadcast position as the vehicle receives it is
  ``+ size`` [m] (a forged or replayed packet stream): the law's view and the gap check's
  second source both see it.

:func:`radar` and :func:`v2v_offset` are compiled with ``inline="always"``: the native
kernel, the shared pipeline (SUMO) and the runtime's simulated sensors
(:class:`platoonlab.runtime.adapter.SimAdapter`) call the same code. Units: m, s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.comms import rng
from platoonlab.config import FAULT_KINDS, Config
from platoonlab.jit import njit

F = npt.NDArray[np.float64]

KIND, VEHICLE, START, END, SIZE = range(5)
"""Columns of a fault row."""
STUCK, DROPOUT, BIAS, NOISE, SPOOF = range(1, 6)
"""Fault codes (0: no fault), :data:`platoonlab.config.FAULT_KINDS` order."""
RADAR, V2V = 1, 2
"""The gap sources (:mod:`platoonlab.step.gapcheck`)."""
NOISE_STREAM = 13
"""Stream kind of the noise-burst draws (``comms.rng`` uses 1-6)."""
EPS = 1e-9
"""Tolerance of the fault window's edges, in units of dt."""


@dataclass(frozen=True)
class FaultKind:
    """One row of the registry: its code, the source it corrupts and what ``size`` is."""

    name: str
    code: int
    source: int
    size: str


KINDS = {
    "stuck": FaultKind("stuck", STUCK, RADAR, "unused"),
    "dropout": FaultKind("dropout", DROPOUT, RADAR, "unused"),
    "bias": FaultKind("bias", BIAS, RADAR, "bias [m]"),
    "noise": FaultKind("noise", NOISE, RADAR, "noise std [m]"),
    "spoof": FaultKind("spoof", SPOOF, V2V, "broadcast position offset [m]"),
}
assert tuple(KINDS) == FAULT_KINDS
BY_CODE = {k.code: k for k in KINDS.values()}
SOURCE_NAMES = {RADAR: "radar", V2V: "v2v"}


def pack(config: Config, width: int | None = None) -> F:
    """``config``'s ``[[faults]]`` as (max(width, faults, 1), 5) rows, padded with kind 0."""
    rows = np.zeros((max(width or 0, len(config.faults), 1), 5))
    for m, f in enumerate(config.faults):
        rows[m] = (KINDS[f.kind].code, f.vehicle, f.start, f.end, f.size)
    return rows


@njit(cache=True, inline="always")
def active(fl: Any, m: int, i: int, t: float, dt: float) -> bool:
    """Is fault row ``m`` on vehicle ``i`` at ``t`` (window ``[start, end)``)?"""
    return bool(
        fl[m, KIND] != 0.0
        and fl[m, VEHICLE] == i
        and t >= fl[m, START] - EPS * dt
        and t < fl[m, END] - EPS * dt
    )


@njit(cache=True, inline="always")
def radar(
    fl: Any, i: int, t: float, dt: float, value: float, held: Any, col: int, seed: Any, k: int
) -> float:
    """Vehicle ``i``'s range reading ``value`` [m] at step ``k`` (``t``) through its active
    radar faults; ``held[i, col]`` and ``held[i, col + 1]`` keep a stuck reading and the
    start of its fault (NaN before the first)."""
    out = value
    for m in range(fl.shape[0]):
        if not active(fl, m, i, t, dt):
            continue
        code = int(fl[m, KIND])
        if code == STUCK:
            if held[i, col + 1] != fl[m, START]:
                held[i, col] = out
                held[i, col + 1] = fl[m, START]
            out = held[i, col]
        elif code == DROPOUT:
            out = math.nan
        elif code == BIAS:
            out += fl[m, SIZE]
        elif code == NOISE:
            out += fl[m, SIZE] * rng.normal(seed, NOISE_STREAM * rng.STREAM_STRIDE + i, k)
    return float(out)


@njit(cache=True, inline="always")
def v2v_offset(fl: Any, i: int, t: float, dt: float) -> float:
    """The offset [m] active spoofs add to the predecessor's position vehicle ``i`` receives."""
    off = 0.0
    for m in range(fl.shape[0]):
        if fl[m, KIND] == SPOOF and active(fl, m, i, t, dt):
            off += fl[m, SIZE]
    return off
