"""The scaled small-gain test: ``inf_D sup_ω σ̄(D T(jω) Γ D^{-1}) < 1``, D constant diagonal.

A stable LTI ``T`` (K x K) closed with a diagonal, possibly time-varying operator
``diag(Φ_1 .. Φ_K)`` with ``||Φ_k||_{L2} <= γ_k`` is L2 stable when
``sup_ω σ̄(T(jω) Γ) < 1``, ``Γ = diag(γ_k)`` (the small-gain theorem: Zames 1966;
Desoer and Vidyasagar, "Feedback Systems: Input-Output Properties", 1975, ch. III).
A constant diagonal D > 0 commutes with the diagonal operator, so the loop of ``D T D^{-1}``
with the same operators is the same loop: any D gives a valid (sufficient) test. D must be
constant: a frequency-dependent scaling does not commute with a time-varying Φ_k.

The scaling used. With ``N_km = sup_ω |T_km(jω)|`` (each entry's H∞ norm, the ω -> ∞
limit included) and any D,
``σ̄(D T Γ D^{-1}) <= σ̄(D |T| Γ D^{-1}) <= σ̄(D N Γ D^{-1})`` (the spectral norm is
monotone on nonnegative matrices), and ``inf_D σ̄(D N Γ D^{-1}) = ρ(N Γ)`` for a nonnegative
matrix (Stoer and Witzgall, "Transformations by diagonal matrices in a normed space",
Numer. Math. 4, 1962; the Perron vectors give the scaling, and for a reducible matrix, a
cascade such as a predecessor-only platoon, the infimum is approached). So

    ρ(N Γ) < 1   =>   the loop with the time-varying operators is L2 stable

deterministic, without an optimiser, monotone in every γ_k (so the largest certified delay
is found by bisection on ρ alone), and more conservative than the best constant D only in
that the entries' peaks are taken at their own frequencies.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.peaks import hinf

F = npt.NDArray[np.float64]
C = npt.NDArray[np.complex128]
Transfer = Callable[[F], C]
"""``T(ω)``: shape ``ω.shape + (K, K)``."""


@dataclass(frozen=True)
class EntryPeaks:
    """``N_km = sup_ω |T_km(jω)|`` and where each is reached [rad/s] (inf: the limit)."""

    norm: F  # (K, K)
    omega: F  # (K, K)

    def radius(self, gamma: F) -> float:
        """``ρ(N Γ)``: the test passes when it is below 1."""
        if self.norm.size == 0:
            return 0.0
        m = self.norm * gamma[None, :]
        if not np.all(np.isfinite(m)):
            return float("inf")
        return float(np.max(np.abs(np.linalg.eigvals(m))))


def entry_peaks(transfer: Transfer, k: int, grid: F, limit: C) -> EntryPeaks:
    """Every entry's sup over ``grid`` [rad/s], refined by
    :func:`platoonlab.analysis.peaks.hinf`, and over ``limit`` (P, K, K), samples of the
    ω -> ∞ limit."""
    rows, cols = np.meshgrid(np.arange(k), np.arange(k), indexing="ij")

    def mag(w: F) -> F:
        # w: (K, K, W); entry (k, m) of T at its own frequencies
        if np.all(w == w[:1, :1]):
            out: F = np.abs(np.moveaxis(transfer(w[0, 0]), 0, -1))
            return out
        t = transfer(w)  # (K, K, W, K, K)
        r, c = rows[..., None], cols[..., None]
        p = np.arange(w.shape[-1])[None, None, :]
        sel: F = np.abs(t[r, c, p, r, c])
        return sel

    peak = hinf(mag, (k, k), grid=grid)
    lim = np.abs(limit).max(axis=0) if limit.size else np.zeros((k, k))
    use = lim > peak.norm
    return EntryPeaks(norm=np.where(use, lim, peak.norm), omega=np.where(use, np.inf, peak.omega))
