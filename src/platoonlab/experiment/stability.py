"""Empirical string stability: |E_i(jω)/E_{i-1}(jω)| from recorded spacing errors.

For each follower ``i >= 2`` the ratio is the H1 estimate ``|P_{e_{i-1} e_i}| /
P_{e_{i-1} e_{i-1}}`` from Welch's averaged periodograms (scipy.signal.csd / welch,
Hann windows, 50 % overlap, each segment's straight-line trend removed: an experiment is
a few transients whose ramps would otherwise leak into every frequency), which is
unbiased by noise on ``e_i``; the coherence says
at which frequencies the data carry the ratio at all (the leader must have excited
them). The analytic curve over it is :func:`platoonlab.analysis.interconnection.
frequency_response` of the same config (``spacing_ratio``, exact in the delay).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import signal

from platoonlab.experiment.tracks import FloatArray

MIN_COHERENCE = 0.5
"""Below this coherence an empirical ratio is shown but not trusted."""

OMEGA_MAX = 4 * np.pi
"""Highest frequency estimated by default [rad/s] (2 Hz): above it a platoon's spacing
errors (lags tau ~ 0.1-1 s) hold sensor noise rather than dynamics."""


@dataclass(frozen=True)
class EmpiricalRatios:
    """``ratio[w, m]`` = |E_{m+2}/E_{m+1}|(jω) at ``omega`` [rad/s] with its coherence."""

    omega: FloatArray
    ratio: FloatArray
    coherence: FloatArray

    def peak(self, min_coherence: float = MIN_COHERENCE) -> FloatArray:
        """Largest trusted ratio per follower pair (NaN where no frequency is trusted)."""
        masked = np.where(self.coherence >= min_coherence, self.ratio, np.nan)
        out = np.full(self.ratio.shape[1], np.nan)
        for m in range(self.ratio.shape[1]):
            if np.isfinite(masked[:, m]).any():
                out[m] = np.nanmax(masked[:, m])
        return out

    def to_dict(self) -> dict[str, object]:
        return {
            "omega": self.omega.tolist(),
            "ratio": self.ratio.T.tolist(),
            "coherence": self.coherence.T.tolist(),
            "peak_trusted": [None if not np.isfinite(x) else float(x) for x in self.peak()],
        }


def spacing_ratios(
    spacing_error: FloatArray, dt: float, segment: float = 20.0, omega_max: float = OMEGA_MAX
) -> EmpiricalRatios:
    """Welch estimate from spacing errors (T, N) [m] sampled every ``dt`` [s].

    ``segment`` is the Welch segment length [s] (shortened to a quarter of the record when
    needed): longer resolves lower frequencies, shorter averages more. Frequencies up to
    ``omega_max`` [rad/s] are returned.
    """
    e = np.nan_to_num(spacing_error[:, 1:] - np.nanmean(spacing_error[:, 1:], axis=0))
    fs = 1.0 / dt
    nper = int(min(round(segment * fs), max(16, e.shape[0] // 4)))
    pairs = max(e.shape[1] - 1, 0)
    if pairs == 0:
        return EmpiricalRatios(np.zeros(0), np.zeros((0, 0)), np.zeros((0, 0)))
    opts = {"fs": fs, "nperseg": nper, "detrend": "linear"}
    f, _ = signal.welch(e[:, 0], **opts)
    ratio = np.zeros((f.size, pairs))
    coh = np.zeros((f.size, pairs))
    for m in range(pairs):
        x, y = e[:, m], e[:, m + 1]
        _, pxx = signal.welch(x, **opts)
        _, pxy = signal.csd(x, y, **opts)
        _, cxy = signal.coherence(x, y, **opts)
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio[:, m] = np.abs(pxy) / pxx
        coh[:, m] = cxy
    keep = (f > 0) & (2 * np.pi * f <= omega_max)
    return EmpiricalRatios(2 * np.pi * f[keep], ratio[keep], coh[keep])
