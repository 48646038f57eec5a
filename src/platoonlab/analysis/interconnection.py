"""The whole platoon's linear loop, for any topology, heterogeneous vehicles and any
controller that offers its linearisation.

Each follower's law enters through its controller's linearisation
(:mod:`platoonlab.control.linearization`)::

    den_i(s) U_i = Σ_j [ p_ij(s) P_j + v_ij(s) V_j + a_ij(s) A_j + u_ij(s) U_j ]
                   + g_i(s) G_i + r_i(s) R_i

with the vehicle ``tau_j s^3 P_j + s^2 P_j = U_j`` (eq. ``vehicel_model``), ``V = s P``,
``A = s^2 P`` and the range sensor ``G_i = P_{i-1} - P_i``, ``R_i = s G_i``. For the paper's
law (:mod:`platoonlab.control.linear`, eq. ``control_input_with_uniform_delay`` with the sign
of DESIGN.md), for every neighbour j of follower i, ahead or behind,

    u_i = - Σ_j [ kp_i (p_i - p_j + σ_ij Σ_k h_k v_k) + kv_i (v_i - v_j) + ka_i (a_i - a_j) ]

with σ_ij = +1 and k = j+1..i for j < i, σ_ij = -1 and k = i+1..j for j > i; a speed v_k
that i does not receive (k neither i nor a neighbour) is replaced by its own v_i. Standstill
gaps and lengths only shift constants and drop out of the linearised loop. Neighbour states
arrive delayed by Δ; the vehicle's own p, v, a too unless ``controller.delay_own_state =
false``; its own command and its range sensor are not delayed.

In the Laplace domain the followers' positions P = [P_1 .. P_{N-1}] obey

    M(s) P = b(s) P_0,      M(s) = A(s) + e^{-Δs} B(s),   b(s) = a_0(s) + e^{-Δs} b_0(s)

where A, B, a_0, b_0 are polynomial (degree 3 for a static law, 3 + deg den for a dynamic
one) and the highest power of A is diagonal. This module builds them and gives the exact
frequency responses (no Padé), the coupling transfer functions ``-M_ij / M_ii`` (the
paper's ``H_l`` on homogeneous MPF) and the string norms;
:mod:`platoonlab.analysis.platoon_stability` decides internal stability from ``det M(s)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.laws import linearization
from platoonlab.analysis.peaks import OMEGA_MAX, FloatArray, Peak, hinf, log_grid
from platoonlab.config import Config
from platoonlab.control.linearization import SIGNALS

ComplexArray = npt.NDArray[np.complex128]

DEGREE = 3  # the highest power of s in M(s) for a static law (tau s^3); more with a dynamic one


def _jw(omega: npt.ArrayLike) -> ComplexArray:
    """``s = jω`` as a complex128 array."""
    return (1j * np.asarray(omega, dtype=np.float64)).astype(np.complex128)


@dataclass(frozen=True)
class Interconnection:
    """Polynomial coefficients of the platoon loop (ascending powers of s, index ``[..., k]``).

    ``a`` and ``b`` are the followers' undelayed and delayed parts of M, shape
    (n, n, D + 1) with D the :attr:`degree`; ``a0`` and ``b0`` the leader's column of the
    right side b(s), shape (n, D + 1); ``headway``
    the followers' h [s]; ``delay`` the uniform Δ [s]. Row/column m is vehicle m + 1.
    """

    a: FloatArray
    b: FloatArray
    a0: FloatArray
    b0: FloatArray
    headway: FloatArray
    delay: float

    @property
    def n(self) -> int:
        """Number of followers."""
        return int(self.a.shape[0])

    @property
    def degree(self) -> int:
        """The highest power of s in M(s): 3 for a static law, more with a dynamic one."""
        return int(self.a.shape[-1]) - 1

    def sub(self, rows: list[int]) -> Interconnection:
        """The loop of followers ``rows`` (0-based follower indices), the others held fixed."""
        idx = np.asarray(rows)
        return Interconnection(
            a=self.a[np.ix_(idx, idx)],
            b=self.b[np.ix_(idx, idx)],
            a0=self.a0[idx],
            b0=self.b0[idx],
            headway=self.headway[idx],
            delay=self.delay,
        )

    # ------------------------------------------------------------------ evaluation
    @staticmethod
    def _poly(coef: FloatArray, s: ComplexArray) -> ComplexArray:
        """Evaluate coefficient arrays ``(..., 4)`` at every s: shape ``s.shape + coef[...]``.

        Horner's scheme with plain broadcasting (no BLAS call per evaluation).
        """
        x = s.reshape(s.shape + (1,) * (coef.ndim - 1))
        out: ComplexArray = np.full(s.shape + coef.shape[:-1], coef[..., -1], dtype=np.complex128)
        for k in range(coef.shape[-1] - 2, -1, -1):
            out = out * x + coef[..., k]
        return out

    def parts(self, omega: FloatArray) -> tuple[ComplexArray, ComplexArray]:
        """``A(jω)`` and ``B(jω)``, shape ``omega.shape + (n, n)``."""
        s = _jw(omega)
        return self._poly(self.a, s), self._poly(self.b, s)

    def phase(self, omega: FloatArray, delay: float | None = None) -> ComplexArray:
        """The delay factor ``e^{-jωΔ}``."""
        dl = self.delay if delay is None else delay
        out: ComplexArray = np.exp(-1j * np.asarray(omega, dtype=np.float64) * dl)
        return out

    def matrix(self, omega: FloatArray, phase: ComplexArray | None = None) -> ComplexArray:
        """``M(jω) = A(jω) + e^{-jωΔ} B(jω)``; ``phase`` overrides ``e^{-jωΔ}``."""
        a, b = self.parts(omega)
        e = (self.phase(omega) if phase is None else phase)[..., None, None]
        out: ComplexArray = a + e * b
        return out

    def rhs(self, omega: FloatArray, phase: ComplexArray | None = None) -> ComplexArray:
        """``b(jω)``, shape ``omega.shape + (n,)``."""
        s = _jw(omega)
        e = (self.phase(omega) if phase is None else phase)[..., None]
        out: ComplexArray = self._poly(self.a0, s) + e * self._poly(self.b0, s)
        return out

    def solve(
        self, omega: FloatArray, phase: ComplexArray | None = None
    ) -> tuple[ComplexArray, ComplexArray]:
        """``P_i/P_0`` and ``X_i = 1 - P_i/P_0`` for every follower, each solved on its own,
        shape ``omega.shape + (n,)`` each.

        ``X`` solves ``M X = M 1 - b``, whose right side is formed from the coefficients
        (row sums), so that the static gains cancel exactly: where ``P_i/P_0 -> 1`` (low ω)
        X keeps its relative precision, where ``P_i/P_0 -> 0`` (high ω) P does.
        """
        s = _jw(omega)
        e = (self.phase(omega) if phase is None else phase)[..., None]
        r = self._poly(self.a.sum(axis=1) - self.a0, s) + e * self._poly(
            self.b.sum(axis=1) - self.b0, s
        )
        rhs = np.stack([self.rhs(omega, phase), r], axis=-1)
        both = np.linalg.solve(self.matrix(omega, phase), rhs).astype(np.complex128)
        return both[..., 0], both[..., 1]

    def positions(self, omega: FloatArray, phase: ComplexArray | None = None) -> ComplexArray:
        """``P_i(jω) / P_0(jω)`` for every follower, shape ``omega.shape + (n,)``."""
        m = self.matrix(omega, phase)
        rhs = self.rhs(omega, phase)[..., None]
        out: ComplexArray = np.linalg.solve(m, rhs)[..., 0].astype(np.complex128)
        return out

    def spacing_errors(
        self,
        omega: FloatArray,
        phase: ComplexArray | None = None,
        solved: tuple[ComplexArray, ComplexArray] | None = None,
    ) -> ComplexArray:
        """``E_i / P_0`` with ``E_i = P_{i-1} - P_i - h_i s P_i``, shape ``omega.shape + (n,)``.

        Each E_i is formed from whichever of P and X (:meth:`solve`; ``solved`` reuses its
        result at the same ``omega`` and ``phase``) has the smaller terms: the
        difference of two numbers close to 1 (``P_{i-1} - P_i`` at low ω) loses the
        precision that ``X_i - X_{i-1}`` keeps.
        """
        p, x = self.solve(omega, phase) if solved is None else solved
        ones = np.ones((*p.shape[:-1], 1))
        p_ahead = np.concatenate([ones, p[..., :-1]], axis=-1)
        x_ahead = np.concatenate([0.0 * ones, x[..., :-1]], axis=-1)
        hs = self.headway * (1j * np.asarray(omega)[..., None])
        from_p = p_ahead - p - hs * p
        from_x = x - x_ahead - hs * (1.0 - x)
        use_x = np.abs(x) + np.abs(x_ahead) < np.abs(p) + np.abs(p_ahead)
        out: ComplexArray = np.where(use_x, from_x, from_p)
        return out

    def coupling(self, omega: FloatArray) -> ComplexArray:
        """``-M_ij(jω) / M_ii(jω)`` with full vehicle indices, shape ``omega.shape + (N, N)``.

        Row i is follower i; column 0 is the leader (``b_i / M_ii``); the diagonal and row 0
        are zero. On homogeneous MPF, ``coupling[..., i, i - l]`` is the paper's ``H_l``.
        """
        m = self.matrix(omega)
        diag = np.diagonal(m, axis1=-2, axis2=-1)
        n = self.n
        out = np.zeros((*np.shape(omega), n + 1, n + 1), dtype=np.complex128)
        out[..., 1:, 1:] = -m / diag[..., :, None]
        idx = np.arange(1, n + 1)
        out[..., idx, idx] = 0.0
        out[..., 1:, 0] = self.rhs(omega) / diag
        return out


# How each view entry of vehicle j reads as a polynomial times P_j (eq. vehicel_model).
def _signal_poly(signal: str, tau: float) -> FloatArray:
    return {
        "p": np.array([1.0]),
        "v": np.array([0.0, 1.0]),
        "a": np.array([0.0, 0.0, 1.0]),
        "u": np.array([0.0, 0.0, 1.0, tau]),
    }[signal]


def _add(target: FloatArray, i: int, j: int, coef: FloatArray) -> None:
    target[i, j, : coef.size] += coef


def build(config: Config) -> Interconnection:
    """The linearised platoon loop of ``config``: any topology, any controller that offers
    its linearisation (:mod:`platoonlab.analysis.laws`).

    Row i is ``den_i(s) (tau_i s^3 + s^2) P_i - [the law's linear terms] = 0``; a term goes
    to the delayed part B when its input arrives Δ late (a neighbour's entries, the own
    p, v, a when ``delay_own_state``), to A otherwise (the own u, the range sensor).
    """
    n_all = config.n
    rows = {i: linearization(config, i) for i in range(1, n_all)}
    terms: dict[int, list[tuple[int, bool, FloatArray]]] = {}
    for i, lin in rows.items():
        out = terms.setdefault(i, [])
        for signal in SIGNALS:
            for j, c in lin.signal(signal).items():
                delayed = j != i or (config.controller.delay_own_state and signal != "u")
                coef = np.polymul(
                    np.array(c)[::-1], _signal_poly(signal, config.vehicles[j].tau)[::-1]
                )
                out.append((j, delayed, coef[::-1]))
        for sensor, shift in ((lin.gap, 0), (lin.gap_rate, 1)):
            if sensor:
                coef = np.concatenate([np.zeros(shift), np.array(sensor)])
                out.append((i - 1, False, coef))  # G = P_{i-1} - P_i, R = s G
                out.append((i, False, -coef))
    plants = {
        i: np.polymul(np.array(lin.den)[::-1], [config.vehicles[i].tau, 1.0, 0.0, 0.0])[::-1]
        for i, lin in rows.items()
    }
    degree = max([DEGREE, *(pl.size - 1 for pl in plants.values())])
    degree = max([degree, *(c.size - 1 for row in terms.values() for _, _, c in row)])
    a = np.zeros((n_all, n_all, degree + 1))
    b = np.zeros((n_all, n_all, degree + 1))
    for i in range(1, n_all):
        _add(a, i, i, plants[i])
        for j, delayed, coef in terms[i]:
            _add(b if delayed else a, i, j, -coef)
    headway = np.array([config.vehicles[i].headway for i in range(1, n_all)])
    return Interconnection(
        a=a[1:, 1:].copy(),
        b=b[1:, 1:].copy(),
        a0=-a[1:, 0].copy(),
        b0=-b[1:, 0].copy(),
        headway=headway,
        delay=config.delay,
    )


# ---------------------------------------------------------------------- frequency domain
@dataclass(frozen=True)
class FrequencyResponse:
    """Exact responses to the leader's position at frequencies ``omega`` [rad/s].

    ``positions[w, m]`` is ``P_{m+1}/P_0`` and ``spacing[w, m]`` is ``E_{m+1}/P_0``.
    """

    omega: FloatArray
    positions: ComplexArray
    spacing: ComplexArray

    @property
    def position_ratio(self) -> ComplexArray:
        """``P_i / P_{i-1}`` for i = 1..N-1 (column m is vehicle m + 1)."""
        ahead = np.concatenate([np.ones((self.omega.size, 1)), self.positions[:, :-1]], axis=1)
        out: ComplexArray = self.positions / ahead
        return out

    @property
    def spacing_ratio(self) -> ComplexArray:
        """``E_i / E_{i-1}`` for i = 2..N-1 (column m is vehicle m + 2)."""
        out: ComplexArray = self.spacing[:, 1:] / self.spacing[:, :-1]
        return out


def frequency_response(config: Config, omega: npt.ArrayLike) -> FrequencyResponse:
    """Positions and spacing errors of every follower relative to P_0, exact in Δ."""
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    ic = build(config)
    solved = ic.solve(w)
    return FrequencyResponse(
        omega=w, positions=solved[0], spacing=ic.spacing_errors(w, solved=solved)
    )


def coupling(config: Config, omega: npt.ArrayLike) -> ComplexArray:
    """Per-vehicle coupling transfer functions ``-M_ij(jω)/M_ii(jω)``, shape ``(W, N, N)``.

    Row i, column j: how follower i's position responds to vehicle j's (column 0: the
    leader). On homogeneous MPF ``[..., i, i - l]`` is the paper's H_l with ``r_i = min(r, i)``.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64))
    return build(config).coupling(w)


@dataclass(frozen=True)
class StringNorms:
    """``||P_i/P_{i-1}||∞`` for i >= 1 and ``||E_i/E_{i-1}||∞`` for i >= 2, with peak ω."""

    position: Peak  # arrays of length N-1 (vehicle m + 1)
    spacing: Peak  # arrays of length N-2 (vehicle m + 2)


def _corner(ic: Interconnection) -> float:
    """``max_i (1 + Σ_j |b_ij,D-1|) / |a_ii,D|`` [rad/s] (``D = 3``: ``a_ii,3 = tau_i``):
    above it the lag dominates every row."""
    d = ic.degree
    lead = np.abs(np.diagonal(ic.a[:, :, d]))
    return float(np.max((1.0 + np.abs(ic.b[:, :, d - 1]).sum(axis=1)) / lead))


OMEGA_LIMIT = 1e6  # "infinite" frequency for the high-frequency limit [rad/s]
LIMIT_PHASES = 720  # samples of the delay factor on the unit circle at OMEGA_LIMIT


def string_norms(ic: Interconnection) -> StringNorms:
    """The ratio norms along the string: dense grid, golden refinement of peaks, and ω -> ∞.

    Spacing-error ratios need not vanish at high frequency (``h s P_i`` tends to a finite
    value); there, ``e^{-jωΔ}`` sweeps the unit circle, so the sup of the limit is taken
    over the delay factor at ``OMEGA_LIMIT``; a norm reached there is reported as
    ``omega = inf``.
    """
    n = ic.n

    def ratios(
        w: FloatArray, phase: ComplexArray | None = None
    ) -> tuple[ComplexArray, ComplexArray]:
        solved = ic.solve(w, phase)
        p = solved[0]
        e = ic.spacing_errors(w, phase, solved)
        ahead = np.concatenate([np.ones((*p.shape[:-1], 1)), p[..., :-1]], axis=-1)
        return p / ahead, e[..., 1:] / e[..., :-1]

    def pick(w: FloatArray, which: int) -> FloatArray:
        # w has shape (count, K): row m holds the frequencies for the ratio of vehicle m.
        if np.all(w == w[:1]):  # the common grid: one solve per frequency
            mags: FloatArray = np.abs(ratios(w[0])[which]).T
            return mags
        vals = ratios(w.T)[which]  # (K, count, count): every ratio at every row's ω
        out: FloatArray = np.abs(np.diagonal(vals, axis1=-2, axis2=-1)).T
        return out

    theta = np.linspace(0.0, 2 * np.pi, LIMIT_PHASES, endpoint=False)
    limit = ratios(np.full(LIMIT_PHASES, OMEGA_LIMIT), np.exp(-1j * theta))

    def with_limit(peak: Peak, lim: ComplexArray) -> Peak:
        top = np.abs(lim).max(axis=0)
        use = top > peak.norm
        return Peak(norm=np.where(use, top, peak.norm), omega=np.where(use, np.inf, peak.omega))

    grid = log_grid(hi=max(OMEGA_MAX, 10.0 * _corner(ic)))
    position = with_limit(hinf(lambda w: pick(w, 0), (n,), grid=grid), limit[0])
    if n >= 2:
        spacing = hinf(lambda w: pick(w, 1), (n - 1,), grid=grid)
        spacing = with_limit(spacing, limit[1])
    else:
        spacing = Peak(norm=np.zeros(0), omega=np.zeros(0))
    return StringNorms(position=position, spacing=spacing)
