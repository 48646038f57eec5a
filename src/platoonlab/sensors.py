"""On-board sensors: range (gap), odometry (speed) and IMU (acceleration) with noise and bias.

A measurement is ``true + bias + std * n`` with ``n`` a standard normal draw of the
run's counter-based generator (:mod:`platoonlab.comms.rng`). The measured speed and
acceleration are what a vehicle uses for itself *and* what it broadcasts; the gap rate of
the range sensor is taken noise-free (a Doppler radar's relative speed).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from platoonlab.comms import rng
from platoonlab.config import SensorsSection
from platoonlab.jit import njit

# Order of the packed vector.
COLUMNS = ("gap_bias", "gap_noise", "speed_bias", "speed_noise", "accel_bias", "accel_noise")
GAP, SPEED, ACCEL = 0, 2, 4


def pack(section: SensorsSection) -> npt.NDArray[np.float64]:
    """``[sensors]`` as the float64 vector the engine reads (order of :data:`COLUMNS`)."""
    return np.array([float(getattr(section, name)) for name in COLUMNS])


@njit(cache=True)
def measure(
    true: float, sens: npt.NDArray[np.float64], which: int, seed: np.uint64, index: int, k: int
) -> float:
    """Measurement ``which`` (GAP, SPEED or ACCEL) of vehicle ``index`` at step ``k``."""
    return noisy(true, sens[which], sens[which + 1], which, seed, index, k)


@njit(cache=True, inline="always")
def noisy(
    true: float, bias: float, std: float, which: int, seed: np.uint64, index: int, k: int
) -> float:
    """:func:`measure` with the bias and std as scalars (the engine's hot path)."""
    value = true + bias
    if std > 0.0:
        kind = rng.GAP_NOISE + which // 2
        value += std * rng.normal(seed, kind * rng.STREAM_STRIDE + index, k)
    return float(value)
