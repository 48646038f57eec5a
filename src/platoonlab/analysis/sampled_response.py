"""Stability and steady sinusoidal responses of the lifted periodic loop.

For ``x_{k+1} = A_k x_k + B_k w_k`` of period L (:mod:`~platoonlab.analysis.sampled_model`)
the monodromy ``Φ = A_{L-1} ... A_0`` maps the state over one hyperperiod T_H; the loop is
internally stable iff the spectral radius of the followers' block of Φ is below 1 (the
leader's block, an autonomous double integrator driven by its profile, is excluded, as the
continuous analysis takes P_0 as the input).

Steady response to the leader profile ``w_k = e^{jθk}`` (``θ = ω T_b``): writing
``x_k = e^{jθk} ξ_{k mod L}`` gives ``ξ_{φ+1} = z^{-1}(A_φ ξ_φ + B_φ)``, ``z = e^{jθ}``, and
periodicity ``ξ_L = ξ_0``::

    (I - z^{-L} Φ) ξ_0 = Σ_m z^{-(L-m)} Ψ_{L,m} B_m,     Ψ_{φ,m} = A_{φ-1} ... A_{m+1}

The steady output ``y_k = C x_k`` is a sum of harmonics ``θ + 2πl/L``; its component at the
forcing frequency (what a least-squares fit of a sinusoid at ω to the simulator's steady
output measures) is the period mean ``Y(ω) = (1/L) Σ_φ C ξ_φ``. The sampled string ratios
are ``P_i/P_{i-1}`` and ``E_i/E_{i-1}`` of these components, for ω in (0, π/T_H]: up to
the Nyquist frequency of the hyperperiod, where no input harmonic folds onto another.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import schur

from platoonlab.analysis.peaks import Peak, hinf, log_grid
from platoonlab.analysis.sampled_model import Lifted

F = npt.NDArray[np.float64]
C = npt.NDArray[np.complex128]

OMEGA_LOW = 1e-3  # lowest frequency of the sampled sweep [rad/s]


def monodromy(lf: Lifted) -> F:
    """``Φ = A_{L-1} ... A_0``."""
    phi = np.eye(lf.layout.size)
    for a in lf.a:
        phi = a @ phi
    return phi


def spectral_radius(lf: Lifted, phi: F | None = None) -> float:
    """Spectral radius of the followers' block of the monodromy (per hyperperiod)."""
    m = monodromy(lf) if phi is None else phi
    fol = lf.layout.follower_block()
    if fol.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(m[np.ix_(fol, fol)]))))


@dataclass(frozen=True)
class Harmonic:
    """Precomputed terms of the fundamental response of one lifted loop."""

    lf: Lifted
    phi: F  # (n, n)
    c_phi: F  # (L, n_out, n): C Φ_φ
    c_g: F  # (L, L, n_out): C Ψ_{φ,m} B_m for m < φ (zero elsewhere)
    g_end: F  # (L, n): Ψ_{L,m} B_m
    schur_t: C  # (n, n): Φ = Q T Q^H, T upper triangular
    schur_q: C

    @classmethod
    def of(cls, lf: Lifted) -> Harmonic:
        steps, nx = lf.a.shape[0], lf.layout.size
        n_out = lf.c.shape[0]
        c_phi = np.zeros((steps, n_out, nx))
        phi = np.eye(nx)
        for k in range(steps):
            c_phi[k] = lf.c @ phi
            phi = lf.a[k] @ phi
        c_g = np.zeros((steps, steps, n_out))
        g_end = np.zeros((steps, nx))
        for m in range(steps):
            g = lf.b[m].copy()
            for k in range(m + 1, steps):
                c_g[k, m] = lf.c @ g
                g = lf.a[k] @ g
            g_end[m] = g
        t, q = schur(phi, output="complex")
        return cls(lf=lf, phi=phi, c_phi=c_phi, c_g=c_g, g_end=g_end, schur_t=t, schur_q=q)

    def outputs(self, omega: npt.ArrayLike) -> C:
        """The forcing-frequency components ``Y(ω)`` of every output, shape ``(W, n_out)``
        (rows of :attr:`Lifted.c`: positions p_0..p_{N-1}, then spacing errors e_1..)."""
        w = np.atleast_1d(np.asarray(omega, dtype=np.float64)).ravel()
        steps, nx = self.g_end.shape
        zinv = np.exp(-1j * w * self.lf.timing.base)  # z^{-1}
        k = np.arange(steps)
        z_rhs = zinv[:, None] ** (steps - k)[None, :]  # (W, L)
        rhs = z_rhs @ self.g_end  # (W, n)
        zl = zinv**steps
        # (I - z^{-L} Φ) ξ_0 = rhs with Φ = Q T Q^H (complex Schur, once): back substitution
        # on the triangular I - z^{-L} T, vectorised over the frequencies.
        r = (rhs @ self.schur_q.conj()).T  # Q^H rhs, (n, W)
        t = self.schur_t
        y = np.zeros_like(r)
        for i in range(nx - 1, -1, -1):
            acc = t[i, i + 1 :] @ y[i + 1 :] if i + 1 < nx else 0.0
            y[i] = (r[i] + zl * acc) / (1.0 - zl * t[i, i])
        xi0 = (self.schur_q @ y).T  # (W, n)
        zphi = zinv[:, None] ** k[None, :]  # (W, L): z^{-φ}
        steps_out = self.c_phi.shape[0] * self.c_phi.shape[1]
        each = (xi0 @ self.c_phi.reshape(steps_out, nx).T).reshape(w.size, steps, -1)
        y1 = np.einsum("wf,wfo->wo", zphi, each)
        lag = k[:, None] - k[None, :]  # φ - m
        zg = np.where((lag > 0)[None], zinv[:, None, None] ** np.maximum(lag, 0)[None], 0.0)
        y2 = np.einsum("wfm,fmo->wo", zg, self.c_g)
        out: C = ((y1 + y2) / steps).astype(np.complex128)
        return out


@dataclass(frozen=True)
class SampledRatios:
    """``P_i/P_{i-1}`` (i = 1..N-1) and ``E_i/E_{i-1}`` (i = 2..N-1) at ``omega``."""

    omega: F
    position: C  # (W, N-1)
    spacing: C  # (W, N-2)


def ratios(h: Harmonic, omega: npt.ArrayLike) -> SampledRatios:
    """The sampled string ratios of the forcing-frequency components at ``omega`` [rad/s]."""
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64)).ravel()
    y = h.outputs(w)
    n = h.lf.spec.n
    p = y[:, :n]
    e = y[:, n:]
    return SampledRatios(omega=w, position=p[:, 1:] / p[:, :-1], spacing=e[:, 1:] / e[:, :-1])


def nyquist(lf: Lifted) -> float:
    """π / T_H [rad/s], the top of the sampled sweep."""
    return float(np.pi / lf.timing.hyperperiod)


@dataclass(frozen=True)
class SampledNorms:
    """Sup over (0, π/T_H] of the sampled ratios, with the frequency of each peak."""

    position: Peak  # length N-1
    spacing: Peak  # length N-2


def sampled_norms(h: Harmonic) -> SampledNorms:
    """Peaks of |P_i/P_{i-1}| and |E_i/E_{i-1}|: a log grid, golden refinement (peaks.hinf)."""
    n = h.lf.spec.n
    top = nyquist(h.lf) * (1.0 - 1e-9)
    grid = log_grid(lo=min(OMEGA_LOW, top / 10.0), hi=top)

    def pick(w: F, which: int) -> F:
        flat = w.ravel()
        r = ratios(h, flat)
        vals = r.position if which == 0 else r.spacing  # (K_total, count)
        rows = np.repeat(np.arange(w.shape[0]), w.shape[1])
        picked = np.abs(vals[np.arange(flat.size), rows])
        return np.asarray(picked.reshape(w.shape), dtype=np.float64)

    position = hinf(lambda w: pick(w, 0), (n - 1,), grid=grid)
    if n >= 3:
        spacing = hinf(lambda w: pick(w, 1), (n - 2,), grid=grid)
    else:
        spacing = Peak(norm=np.zeros(0), omega=np.zeros(0))
    return SampledNorms(position=position, spacing=spacing)
