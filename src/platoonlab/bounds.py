"""The largest inputs platoonlab accepts, each with its unit and reason (issue 12).

A config may not hold ``inf`` or ``nan`` anywhere, and each physical quantity has a range
beyond which it describes no vehicle, road or radio: past it a value only reaches the
floating-point corners of the analysis (overflowing ``ω^3``, crossing delays that repeat a
billion times) or asks the simulator for more memory than the machine has. The config
model (:mod:`platoonlab.config`) applies the per-field bounds; the commands apply the
size limits (vehicles, grid points, memory) before their expensive work starts. The
README's "Limits" lists the same values.
"""

from __future__ import annotations

import os
import resource

# --------------------------------------------------------------------------- config fields
TAU_MIN = 1e-3
"""Smallest powertrain lag [s]: 1 ms, far quicker than any powertrain (0.1-1 s)."""
TAU_MAX = 100.0
"""Largest powertrain lag [s]: a lag of minutes describes no vehicle."""
GAIN_MAX = 1e6
"""Largest magnitude of a controller parameter [SI]: a gain of 1e6 commands 1e6 m/s^2 for
a 1 m error; the analysis stays exact up to it, beyond it ``ω^3`` overflows."""
HEADWAY_MAX = 100.0
"""Largest time headway [s] (road practice: 0.3-3 s)."""
DISTANCE_MAX = 1e4
"""Largest length, standstill gap or sensor offset/noise [m]: 10 km."""
POSITION_MAX = 1e9
"""Largest |initial position| [m]: float64 keeps sub-micrometre steps below it."""
SPEED_MAX = 1e3
"""Largest speed [m/s] (Mach 3)."""
ACCEL_MAX = 1e3
"""Largest acceleration, command or deceleration [m/s^2] (100 g)."""
JERK_MAX = 1e6
"""Largest jerk limit [m/s^3]."""
BARRIER_RATE_MAX = 1e6
"""Largest barrier rate of the safety supervisor [1/s^2] (``safety.rate``): past it the
ceiling -decel + rate h is a switch for any gap resolvable in float64."""
CHECK_SIGMAS_MAX = 1e6
"""Largest threshold or drift of the gap check [standard deviations] (``[gap_check]``):
past it no fault of a size below ``DISTANCE_MAX`` would ever be detected."""
DELAY_MAX = 60.0
"""Largest communication delay, jitter or timeout [s]: a state a minute old is a lost link;
the exact analysis also lists every crossing delay up to 3 Δ."""
DURATION_MAX = 1e7
"""Longest simulated time, segment time or clock offset [s]: 116 days."""
DT_MIN = 1e-6
"""Smallest integration step [s]."""
RATE_MAX = 1e6
"""Highest loop, beacon or resampling rate [Hz] (1/sim.dt bounds the simulated ones)."""
OMEGA_MAX = 1e4
"""Highest angular frequency of a leader sine [rad/s]."""
PHASE_MAX = 1e4
"""Largest |phase| of a leader sine [rad]."""
VEHICLES_MAX = 10_000
"""Most vehicles in a config (the commands have lower limits of their own)."""
TIME_SCALE_MAX = 1e3
"""Largest platform time scale [-]."""
WALL_MAX = 3600.0
"""Longest heartbeat, timeout or bag segment [s, wall clock]."""

# --------------------------------------------------------------------------- command sizes
ANALYZE_VEHICLES_MAX = 64
"""Most vehicles ``analyze`` takes: the exact whole-platoon analysis costs ~N^4 (N = 64:
about 40 s on one loaded core; N = 100: over 5 minutes)."""
MAP_POINTS_MAX = 250_000
"""Most grid points of a closed-form ``map`` (500 x 500)."""
MAP_SECONDS_PER_POINT = 7e-4
"""Cost of one closed-form map point [s] on a loaded core (r = 2; 300 x 300 took 65 s; an
idle core does ~13,000 points/s, see bench_map): 250,000 points take at most ~3 minutes."""
MAP_GENERAL_WORK_MAX = 40_000
"""Most grid points x vehicles^2 of a ``map`` that needs the general analysis (one exact
``analyze`` per point, ~0.1 s for 4 vehicles): 2,500 points for 4 vehicles, 400 for 10."""


def memory_limit() -> int:
    """Bytes a run may plan to hold: half the physical memory, and half the address-space
    limit (``ulimit -v``) when there is one; ``PLATOONLAB_MEMORY_LIMIT`` (bytes) overrides."""
    env = os.environ.get("PLATOONLAB_MEMORY_LIMIT")
    if env:
        try:
            return max(0, int(float(env)))
        except ValueError:
            pass
    limits = []
    try:
        limits.append(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE") // 2)
    except (OSError, ValueError):
        limits.append(4 << 30)
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft != resource.RLIM_INFINITY:
        limits.append(soft // 2)
    return int(min(limits))


def human_bytes(n: float) -> str:
    """``n`` bytes as ``12.3 GB`` (powers of 1000)."""
    for unit in ("B", "kB", "MB", "GB", "TB", "PB"):
        if abs(n) < 1000 or unit == "PB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000
    return f"{n:.1f} PB"  # pragma: no cover
