"""Exact internal stability of the whole platoon: ``det(A(s) + e^{-Δs} B(s)) = 0``.

M(s) is the loop of :mod:`platoonlab.analysis.interconnection`; ``det M`` is a retarded
quasi-polynomial (the undelayed ``tau_i s^D`` leads; a delayed s^D term, from a law that
feeds a received command forward, makes it neutral and is accepted while the delayed part
of the lead is smaller than the undelayed one), so its right-half-plane roots change only
when roots cross the imaginary axis. Roots at Δ = 0 come from the block companion
matrix of the polynomial matrix; imaginary-axis crossings from the ω at which the pencil
``A(jω) + z B(jω)`` has an eigenvalue on |z| = 1 (a log scan of the count of eigenvalues
inside the unit circle, refined by bisection, up to a rigorous frequency bound); crossing
delays ``Δ_k = (θ + 2πk)/ω`` with ``z = e^{-jθ}``; crossing directions from the left and
right null vectors u, v::

    sign Re ds/dΔ = sign Re[ u^H (A'(s) + z B'(s)) v / (s z u^H B(s) v) ]   at s = jω

(the Δ-dependent part of (ds/dΔ)^{-1}, -Δ/s, is imaginary on the axis, so the direction is
the same for every k). Counting crossings from Δ = 0 gives the verdict at any Δ (stability
switches included) and the delay margin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.interconnection import ComplexArray, Interconnection
from platoonlab.analysis.peaks import FloatArray
from platoonlab.errors import AnalysisError

SCAN_OMEGA_MIN = 1e-5  # lowest frequency scanned for axis crossings [rad/s]
SCAN_POINTS = 4000  # log-spaced scan points for axis crossings
BISECTIONS = 60  # bisection steps refining each crossing frequency
_SINGULAR_RTOL = 1e-12  # σ_min/σ_max of M(0) below which det M(0) = 0 [-]
_ZERO_ROOT_TOL = 1e-6  # |λ| below which a root is the s = 0 root when det M(0) = 0 [1/s]
_RHP_TOL = 1e-9  # relative Re λ above which a root is in the right half-plane
_DEFECTIVE_RTOL = 1e-9  # |u^H B v| / ||B|| below which the pencil eigenvalue is defective


@dataclass(frozen=True)
class Crossing:
    """Roots ``±jω`` of det M at the delays ``delay0 + 2πk/ω``, k = 0, 1, ...

    One per pencil eigenvalue reaching the unit circle: identical loops of several vehicles
    give several crossings with the same ω and delays.
    """

    omega: float  # [rad/s]
    delay0: float  # smallest crossing delay [s]
    direction: int  # +1: into the right half-plane as Δ grows; -1: back

    @property
    def period(self) -> float:
        """Spacing of the crossing delays, ``2π/ω`` [s]."""
        return 2 * np.pi / self.omega

    def passed(self, delay: float) -> int:
        """How many crossing delays lie strictly below ``delay``."""
        if delay <= self.delay0:
            return 0
        return int(np.ceil((delay - self.delay0) / self.period))


@dataclass(frozen=True)
class PlatoonStability:
    """Exact internal stability of the whole loop ``det M(s) = 0``."""

    stable: bool  # at the configured Δ
    delay_margin: float  # [s]: stable for every Δ in [0, margin)
    rhp_at_zero: int  # right-half-plane roots at Δ = 0
    rhp: int  # right-half-plane roots at the configured Δ
    root_at_origin: bool  # det M(0) = 0: a root at s = 0 for every Δ
    rightmost_at_zero: float  # largest Re of the roots at Δ = 0 [1/s]
    crossings: tuple[Crossing, ...]

    def stable_intervals(self, horizon: float) -> tuple[tuple[float, float], ...]:
        """The delays in [0, horizon] [s] with internal stability, as (start, end) intervals.

        Counts the right-half-plane roots from Δ = 0 through every crossing delay, so a
        loop that is unstable at Δ = 0, or that switches back to stability, is described
        exactly; an interval ending at ``horizon`` may continue beyond it.
        """
        if self.root_at_origin:
            return ()
        events = sorted(
            (c.delay0 + k * c.period, 2 * c.direction)
            for c in self.crossings
            for k in range(int(max(0.0, (horizon - c.delay0) / c.period)) + 1)
            if c.delay0 + k * c.period < horizon
        )
        out = []
        count = self.rhp_at_zero
        start: float | None = 0.0 if count <= 0 else None
        for delay, change in events:
            count += change
            if start is not None and count > 0:
                out.append((start, delay))
                start = None
            elif start is None and count <= 0:
                start = delay
        if start is not None:
            out.append((start, horizon))
        return tuple(out)


def roots_delay_free(ic: Interconnection) -> ComplexArray:
    """Roots of ``det(A(s) + B(s))`` (Δ = 0) from the block companion matrix."""
    n = ic.n
    d = ic.degree
    c = ic.a + ic.b
    top = c[:, :, d]
    lead = np.diagonal(top)
    diagonal = not np.any(top - np.diag(lead))
    a_top = ic.a[:, :, d]
    if np.any(np.diagonal(a_top) == 0) or np.any(a_top - np.diag(np.diagonal(a_top))):
        raise AnalysisError(f"interconnection: the undelayed s^{d} coefficient must be diagonal")
    if not diagonal and np.linalg.cond(top) > 1e12:
        raise AnalysisError(f"interconnection: the s^{d} coefficient is singular")
    comp = np.zeros((d * n, d * n))
    for k in range(d - 1):
        comp[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n] = np.eye(n)
    for k in range(d):
        row = c[:, :, k] / lead[:, None] if diagonal else np.linalg.solve(top, c[:, :, k])
        comp[(d - 1) * n :, k * n : (k + 1) * n] = -row
    roots: ComplexArray = np.linalg.eigvals(comp).astype(np.complex128)
    return roots


def _scan_upper(ic: Interconnection) -> float:
    """A frequency above which ``A(jω) + z B(jω)`` cannot be singular for |z| = 1 [rad/s].

    Split A into its diagonal and the rest O (the range sensor's undelayed terms; zero for
    the paper's law): ``|a_ii(jω)| >= a_ii,D ω^D - Σ_{k<D} |a_ii,k| ω^k`` and
    ``||O(jω) + z B(jω)||_2 <= Σ_k (||O_k||_2 + ||B_k||_2) ω^k``; beyond the largest root of
    the difference the pencil has no eigenvalue on the unit circle.
    """
    d = ic.degree
    diag = np.diagonal(ic.a, axis1=0, axis2=1).T  # (n, D + 1)
    off = ic.a - np.einsum("ik,ij->ijk", diag, np.eye(ic.n))
    tau_min = float(np.abs(diag[:, d]).min())
    cs = [
        float(
            np.abs(diag[:, k]).max()
            + np.linalg.norm(ic.b[:, :, k], 2)
            + (np.linalg.norm(off[:, :, k], 2) if np.any(off[:, :, k]) else 0.0)
        )
        for k in range(d)
    ]
    b_top = float(np.linalg.norm(ic.b[:, :, d], 2) + np.linalg.norm(off[:, :, d], 2))
    if b_top >= tau_min:
        raise AnalysisError(
            f"interconnection: the delayed s^{d} terms are as large as the undelayed ones"
            " (a neutral loop the analysis does not cover)"
        )
    roots = np.roots([tau_min - b_top, *(-c for c in cs[::-1])])
    real = roots[np.abs(roots.imag) < 1e-9 * np.maximum(1, np.abs(roots))].real
    top = float(real.max()) if real.size else 1.0
    return max(1.0, 1.05 * top)


def _inside_count(ic: Interconnection, omega: FloatArray) -> npt.NDArray[np.int64]:
    """Eigenvalues z of ``A + z B`` with |z| < 1, i.e. of ``-A^{-1} B`` with modulus > 1."""
    a, b = ic.parts(omega)
    w = np.linalg.eigvals(-np.linalg.solve(a, b))
    count: npt.NDArray[np.int64] = np.sum(np.abs(w) > 1.0, axis=-1).astype(np.int64)
    return count


def _crossings(ic: Interconnection) -> tuple[Crossing, ...]:
    top = _scan_upper(ic)
    grid = np.geomspace(SCAN_OMEGA_MIN, top, SCAN_POINTS)
    count = _inside_count(ic, grid)
    k = np.nonzero(np.diff(count))[0]
    lo, hi = grid[k], grid[k + 1]
    c_lo = count[k]
    mult = np.abs(count[k + 1] - c_lo)
    for _ in range(BISECTIONS):
        mid = np.sqrt(lo * hi)
        same = _inside_count(ic, mid) == c_lo
        lo = np.where(same, mid, lo)
        hi = np.where(same, hi, mid)
    out = []
    # |λ| of -A^{-1}B falling through 1 as ω grows moves roots into the right half-plane
    # (Cooke & van den Driessche 1986, sign F'(ω) with F = |P|^2 (1 - |λ|^2)).
    count_sign = -np.sign(count[k + 1] - c_lo)
    for w, m, fallback in zip(np.sqrt(lo * hi), mult, count_sign, strict=True):
        a, b = ic.parts(np.asarray(w))
        eig = np.linalg.eigvals(-np.linalg.solve(a, b))
        # The m eigenvalues reaching the unit circle here may differ in phase (a ring of
        # vehicles gives equal moduli, different arguments): one crossing each.
        for best in eig[np.argsort(np.abs(np.abs(eig) - 1.0))[:m]]:
            z = 1.0 / best  # e^{-jωΔ} at the crossing
            delay0 = float(np.mod(-np.angle(z), 2 * np.pi) / w)
            direction = _direction(ic, w, z, fallback=int(fallback))
            out.append(Crossing(omega=float(w), delay0=delay0, direction=direction))
    return tuple(out)


def _direction(ic: Interconnection, w: float, z: complex, fallback: int) -> int:
    """Crossing direction from the null vectors; ``fallback`` (the scan's count change)
    where the eigenvalue is defective.

    Identical vehicles give a repeated pencil eigenvalue with one Jordan chain: then
    ``u^H B v = 0`` and the first-order formula is 0/0, while every copy crosses as the
    scalar loop does, which is what the count of eigenvalues inside the circle shows.
    """
    s = 1j * w
    a, b = ic.parts(np.asarray(w))
    u_mat, _, vh = np.linalg.svd(a + z * b)
    u = u_mat[:, -1]
    v = vh[-1].conj()
    powers = np.arange(ic.degree + 1)
    dpow = powers[1:] * s ** (powers[1:] - 1)
    da = np.tensordot(ic.a[:, :, 1:], dpow, axes=(-1, 0))
    db = np.tensordot(ic.b[:, :, 1:], dpow, axes=(-1, 0))
    num = u.conj() @ (da + z * db) @ v
    den = s * z * (u.conj() @ b @ v)
    scale = abs(s) * float(np.linalg.norm(b, 2))
    if not abs(den) > _DEFECTIVE_RTOL * scale:
        return fallback
    ratio = (num / den).real
    return int(np.sign(ratio)) if np.isfinite(ratio) and ratio != 0 else fallback


def stability(ic: Interconnection, delay: float | None = None) -> PlatoonStability:
    """Exact internal stability of ``det(A(s) + e^{-Δs} B(s)) = 0`` at Δ and its margin."""
    dl = ic.delay if delay is None else delay
    roots = roots_delay_free(ic)
    # det M(0) = det(A_0 + B_0) does not depend on Δ: a root at s = 0 for every delay.
    sv = np.linalg.svd(ic.a[:, :, 0] + ic.b[:, :, 0], compute_uv=False)
    at_origin = bool(sv[-1] <= _SINGULAR_RTOL * max(1.0, float(sv[0])))
    moving = roots[np.abs(roots) >= _ZERO_ROOT_TOL] if at_origin else roots
    n0 = int(np.sum(moving.real > _RHP_TOL * np.maximum(1.0, np.abs(moving))))
    crossings = _crossings(ic) if np.any(ic.b) else ()
    rhp = n0 + 2 * sum(c.direction * c.passed(dl) for c in crossings)
    first = min((c.delay0 for c in crossings), default=float("inf"))
    margin = 0.0 if (n0 > 0 or at_origin) else first
    return PlatoonStability(
        stable=rhp <= 0 and not at_origin,
        delay_margin=margin,
        rhp_at_zero=n0,
        rhp=max(rhp, 0),
        root_at_origin=at_origin,
        rightmost_at_zero=float(roots.real.max()),
        crossings=crossings,
    )
