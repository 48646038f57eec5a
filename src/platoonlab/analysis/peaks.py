"""Vectorised H∞ norms: a dense log grid, then golden-section refinement of the peaks.

The sup of a magnitude over ω >= 0 is found for many systems at once: the magnitude is
evaluated on one log grid for every system (arrays of shape ``S + (W,)``), the ``n_peaks``
highest local maxima of each system are bracketed by their grid neighbours and refined
together by golden-section search in log ω. With 100 points per decade and 40 golden steps
the norm is exact to far better than 1e-4 for the peaks the grid resolves.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Magnitude = Callable[[FloatArray], FloatArray]
"""``f(omega) -> |G(j omega)|``, elementwise; ``omega`` has shape ``S + (K,)``."""

OMEGA_MIN = 1e-4  # lowest grid frequency [rad/s]
OMEGA_MAX = 1e3  # highest grid frequency [rad/s]
PER_DECADE = 100  # grid density [points/decade]
GOLDEN_STEPS = 40  # bracket shrinks by 0.618**40 ~ 4e-9
LIMIT_RTOL = 1e-9  # relative closeness to the lowest grid value that means "ω -> 0"
INV_PHI = (np.sqrt(5.0) - 1.0) / 2.0


def log_grid(
    lo: float = OMEGA_MIN, hi: float = OMEGA_MAX, per_decade: int = PER_DECADE
) -> FloatArray:
    """Log-spaced frequencies [rad/s] from ``lo`` to ``hi``."""
    n = int(np.ceil(np.log10(hi / lo) * per_decade)) + 1
    return np.geomspace(lo, hi, n)


@dataclass(frozen=True)
class Peak:
    """``norm = sup_ω |G(jω)|`` and the ``omega`` [rad/s] where it is reached (arrays)."""

    norm: FloatArray
    omega: FloatArray


def hinf(
    magnitude: Magnitude,
    shape: tuple[int, ...],
    *,
    grid: FloatArray | None = None,
    at_zero: FloatArray | None = None,
    n_peaks: int = 3,
) -> Peak:
    """The H∞ norm of every system of batch shape ``shape``.

    A sup found in the first two grid cells, or within ``LIMIT_RTOL`` of the value at the
    lowest grid frequency, is the ω -> 0 limit; it is reported with ``omega = 0``.
    ``at_zero``, when given, is ``|G(0)|`` (shape ``shape``): the sup also considers ω = 0,
    and a norm reached there is reported with ``omega = 0``.
    """
    w = log_grid() if grid is None else np.asarray(grid, dtype=np.float64)
    magnitude = _unbounded_nan(magnitude)
    mag = magnitude(np.broadcast_to(w, (*shape, w.size)))
    padded = np.concatenate(
        [np.full((*shape, 1), -np.inf), mag, np.full((*shape, 1), -np.inf)], axis=-1
    )
    is_max = (padded[..., 1:-1] >= padded[..., :-2]) & (padded[..., 1:-1] >= padded[..., 2:])
    score = np.where(is_max, mag, -np.inf)
    k = min(n_peaks, w.size)
    idx = np.argpartition(-score, k - 1, axis=-1)[..., :k]
    valid = np.take_along_axis(is_max, idx, axis=-1)
    logw = np.log(w)
    a = logw[np.clip(idx - 1, 0, w.size - 1)]
    b = logw[np.clip(idx + 1, 0, w.size - 1)]
    x, fx = _golden(magnitude, a, b)
    fx = np.where(valid, fx, -np.inf)
    # A refined value below its grid value (flat plateau at an end) keeps the grid point.
    grid_val = np.take_along_axis(mag, idx, axis=-1)
    better = fx >= grid_val
    fx = np.where(better, fx, np.where(valid, grid_val, -np.inf))
    x = np.where(better, x, logw[idx])
    best = np.argmax(fx, axis=-1)[..., None]
    norm = np.take_along_axis(fx, best, axis=-1)[..., 0]
    omega = np.exp(np.take_along_axis(x, best, axis=-1)[..., 0])
    # A sup within the first grid cells (or equal to the lowest grid value to LIMIT_RTOL)
    # is the ω -> 0 limit of a magnitude flat there to rounding: reported at ω = 0.
    low = (omega <= w[min(2, w.size - 1)]) | (norm <= mag[..., 0] * (1 + LIMIT_RTOL))
    omega = np.where(low, 0.0, omega)
    if at_zero is not None:
        z = np.broadcast_to(np.asarray(at_zero, dtype=np.float64), shape)
        use_zero = z >= norm
        norm = np.where(use_zero, z, norm)
        omega = np.where(use_zero, 0.0, omega)
    return Peak(norm=np.asarray(norm, dtype=np.float64), omega=np.asarray(omega, np.float64))


def _unbounded_nan(magnitude: Magnitude) -> Magnitude:
    """A NaN magnitude (0/0 at a pole on the axis) counts as unbounded."""

    def safe(w: FloatArray) -> FloatArray:
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            m = magnitude(w)
        return np.where(np.isnan(m), np.inf, m)

    return safe


def _golden(magnitude: Magnitude, a: FloatArray, b: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Maximise ``magnitude(exp(x))`` on every bracket ``[a, b]`` of log ω at once."""
    a = a.copy()
    b = b.copy()
    c = b - INV_PHI * (b - a)
    d = a + INV_PHI * (b - a)
    fc = magnitude(np.exp(c))
    fd = magnitude(np.exp(d))
    for _ in range(GOLDEN_STEPS):
        left = fc >= fd  # the max lies in [a, d]
        b = np.where(left, d, b)
        a = np.where(left, a, c)
        c_new = np.where(left, b - INV_PHI * (b - a), d)
        d_new = np.where(left, c, a + INV_PHI * (b - a))
        fnew = magnitude(np.exp(np.where(left, c_new, d_new)))
        fc, fd = np.where(left, fnew, fd), np.where(left, fc, fnew)
        c, d = c_new, d_new
    x = np.where(fc >= fd, c, d)
    return x, np.maximum(fc, fd)
