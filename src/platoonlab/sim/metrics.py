"""Metrics of a run: spacing-error norms, string amplification, collisions, fallback episodes.

Definitions (per follower i >= 1, samples t_k of step dt):

* ``max_abs_spacing_error`` ||e_i||_∞ = max_k |e_i(t_k)| [m];
* ``rms_spacing_error`` sqrt(mean_k e_i(t_k)^2) [m];
* ``l2_spacing_error`` ||e_i||_2 = sqrt(Σ_k e_i(t_k)^2 dt) [m s^0.5];
* ``min_gap`` [m], ``max_abs_jerk`` max_k |a_i(t_{k+1}) - a_i(t_k)| / dt [m/s^3];
* ``interventions``, ``intervention_time`` [s] and ``max_intervention`` [m/s^2] (the safety
  supervisor on only): episodes with u != u_nominal, their total time and the largest
  |u_nominal - u| (:mod:`platoonlab.step.safety`);
* string amplification ``||e_i|| / ||e_{i-1}||`` for i >= 2, in L2 and L∞: values above 1
  mean that the disturbance grows along the string (cf. eq. ``string_stability_specification``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.sim.kernel import (
    FALLBACK,
    M_EMAX,
    M_ESQ,
    M_GAP,
    M_JERK,
    M_SFMAX,
    M_SFN,
    M_SFT,
)

F = npt.NDArray[np.float64]


def vehicle_metrics(
    metrics: F, samples: int, dt: float, *, safety: bool = False
) -> list[dict[str, Any]]:
    """Per-vehicle metrics of one run from the kernel's accumulators ``(N, METRICS)``
    (``safety``: with the supervisor's, for the followers)."""
    out: list[dict[str, Any]] = []
    for i, m in enumerate(metrics):
        row: dict[str, Any] = {"vehicle": i, "max_abs_jerk": float(m[M_JERK])}
        if i > 0:
            row.update(
                max_abs_spacing_error=float(m[M_EMAX]),
                rms_spacing_error=math.sqrt(m[M_ESQ] / max(samples, 1)),
                l2_spacing_error=math.sqrt(m[M_ESQ] * dt),
                min_gap=float(m[M_GAP]),
            )
            if safety:
                row.update(
                    interventions=int(m[M_SFN]),
                    intervention_time=float(m[M_SFT]),
                    max_intervention=float(m[M_SFMAX]),
                )
        out.append(row)
    return out


def interventions(t: F, du: F, dt: float) -> list[dict[str, Any]]:
    """The safety supervisor's episodes per follower from its trace ``du = u_nominal - u``
    (T, N) [m/s^2]: ``{vehicle, start [s], duration [s], max_departure [m/s^2]}`` (None when
    the law's command was not finite: the supervisor braked), sorted by start."""
    episodes: list[dict[str, Any]] = []
    for i in range(1, du.shape[1]):
        on = du[:, i] != 0.0  # NaN (a non-finite law) counts
        edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
        for s, e in zip(np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0], strict=True):
            part = np.abs(du[s:e, i])
            finite = part[np.isfinite(part)]
            episodes.append(
                {
                    "vehicle": i,
                    "start": float(t[s]),
                    "duration": float((e - s) * dt),
                    "max_departure": float(finite.max()) if finite.size else None,
                }
            )
    episodes.sort(key=lambda ep: (ep["start"], ep["vehicle"]))
    return episodes


NORM_FLOOR = 1e-9
"""[m, m s^0.5] a spacing-error norm at or below this is round-off of a zero error (a
follower that was never disturbed): a ratio over it says nothing and is not given."""


def amplification(norms: F) -> list[float | None]:
    """``norms[i] / norms[i-1]`` for followers i >= 2 (None where the denominator is at most
    :data:`NORM_FLOOR`)."""
    return [
        float(norms[i] / norms[i - 1]) if norms[i - 1] > NORM_FLOOR else None
        for i in range(2, len(norms))
    ]


def collisions(t: F, gap: F) -> list[dict[str, Any]]:
    """Every onset of ``gap <= 0``: time [s], vehicle, its predecessor and the gap [m]."""
    events: list[dict[str, Any]] = []
    hit = np.nan_to_num(gap, nan=1.0) <= 0.0
    onset = hit & ~np.vstack([np.zeros((1, gap.shape[1]), bool), hit[:-1]])
    for k, i in zip(*np.nonzero(onset), strict=True):
        events.append(
            {
                "t": float(t[k]),
                "vehicle": int(i),
                "predecessor": int(i) - 1,
                "gap": float(gap[k, i]),
            }
        )
    events.sort(key=lambda e: (e["t"], e["vehicle"]))
    return events


def fallback_episodes(t: F, mode: npt.NDArray[np.int8]) -> list[dict[str, Any]]:
    """Intervals in fallback per vehicle: start [s] and end [s] (None if still in fallback)."""
    episodes: list[dict[str, Any]] = []
    for i in range(mode.shape[1]):
        on = mode[:, i] == FALLBACK
        edges = np.diff(np.concatenate([[0], on.astype(np.int8), [0]]))
        starts = np.nonzero(edges == 1)[0]
        ends = np.nonzero(edges == -1)[0]
        for s, e in zip(starts, ends, strict=True):
            episodes.append(
                {"vehicle": i, "start": float(t[s]), "end": float(t[e]) if e < len(t) else None}
            )
    episodes.sort(key=lambda ep: (ep["start"], ep["vehicle"]))
    return episodes
