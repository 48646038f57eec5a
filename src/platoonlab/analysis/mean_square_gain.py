"""Mean-square string-stability gains of the sampled loop under Bernoulli loss with hold.

Definition. The leader's command is a sinusoid ``w_k = cos(ω t_k)`` (:mod:`~platoonlab.
analysis.sampled_response` takes the same input); under i.i.d. Bernoulli loss the state is
random. The mean-square gain from ``y_{i-1}`` to ``y_i`` (spacing errors e, or positions p)
at ω is the ratio of the stationary time-averaged second moments::

    g_i(ω) = sqrt( P_i(ω) / P_{i-1}(ω) ),   P_o(ω) = lim_{K->∞} (1/K) Σ_{k<K} E[y_{o,k}²]

and the reported gain is its sup over ω in (0, π/T_H), the sampled Nyquist band of
:mod:`~platoonlab.analysis.sampled`. It is what a batch of runs measures (the mean over runs
of a long time average of y²), it scales out the amplitude, and without loss it is the RMS
ratio of the deterministic steady response (all of its harmonics ``ω + 2πl/T_H``; the
sampled ratios of :mod:`~platoonlab.analysis.sampled` take the forcing-frequency component
only, so the two agree to the harmonics' share, small well below Nyquist). A white-noise
leader would be the other usual choice; a sinusoid is kept because it gives the gain as a
function of ω, as the loss-free criterion, and the worst ω is the one a string amplifies.

Derivation. On the lifted grid (:mod:`~platoonlab.analysis.sampled_model`, every loop on its
tick; the full grid, the leader included, since the leader drives the loop) one base step is
``x_{k+1} = A_k(σ_k) x_k + B_k w_k`` with ``A_k(σ) = A_k(0) + Σ_l σ_l D_{k,l}`` (affine in
each link's arrival ``σ_l``, :mod:`~platoonlab.analysis.mean_square`) and B_k free of σ (the
leader's command reaches its own plant only). With ``σ̄_l = 1 - q_l``, ``Ā_k = A_k(σ̄)``:

1. Mean ``m_k = E x_k``: ``m_{k+1} = Ā_k m_k + B_k w_k`` (σ_k is independent of x_k). Its
   steady response is ``m_k = Re(ξ_{k mod L} e^{jθk})``, ``θ = ω T_b``, with
   ``ξ_{φ+1} = z^{-1}(Ā_φ ξ_φ + B_φ)``, ``z = e^{jθ}``, and ``(I - z^{-L} Φ̄) ξ_0 = g``
   where g is that recursion run from ``ξ = 0`` over one hyperperiod.
2. Fluctuation ``x̃ = x - m``: ``x̃_{k+1} = A_k(σ_k) x̃_k + Σ_l (σ_l - σ̄_l) D_{k,l} m_k``; the
   leader's entries are deterministic, so x̃ lives on the followers' block f. Its covariance
   (cross terms vanish: ``E[σ_l - σ̄_l] = 0``, independent links, E x̃ = 0)::

       Q_{k+1} = 𝓛_k(Q_k) + R_k,  𝓛_k(Q) = Ā Q Ā^T + Σ_l v_l D Q D^T,  v_l = q_l (1 - q_l)
       R_k = Σ_l v_l D_{k,l} m_k m_k^T D_{k,l}^T          (rows f; D, Ā restricted to f)

   ``m m^T = ½ Re(ξ ξ^H) + ½ Re(ξ ξ^T e^{2jθk})``; the second part drives a response at
   ``2θ + 2πl/L`` whose time average is zero for θ L < π (ω < π/T_H), so only the
   L-periodic forcing ``R_φ = ½ Σ_l v_l Re(d d^H)``, ``d = D_{φ,l} ξ_φ``, counts.
3. Time average without solving for Q at every ω (the adjoint): with ``C_o = c_o^T c_o``
   (output row c_o on f) and the L-periodic ``V_φ = C_o + 𝓛*_{φ+1}(V_{φ+1})``,
   ``𝓛*(V) = Ā^T V Ā + Σ_l v_l D^T V D``, summing the series ``Q_φ = Σ_j 𝓛...𝓛(R)`` gives
   ``(1/L) Σ_φ <C_o, Q_φ> = (1/L) Σ_φ <V_φ, R_φ>``. V depends on the loss, not on ω: one
   fixed point ``(I - 𝓜*) V_0 = U_0`` per output (GMRES on the matrix map), then the
   backward recursion. So::

       P_o(ω) = (1/L) Σ_φ [ ½ |c_o ξ_φ|² + ½ Σ_l v_l Re(d^H V_{o,φ} d) ]

   It exists when the loop is mean-square stable (ρ₂ < 1, which implies ρ(Φ̄) < 1); else
   the gains are infinite.

Sources: the second-moment recursion of a jump linear system with i.i.d. modes and a
deterministic input (Costa, Fragoso and Marques, "Discrete-Time Markov Jump Linear
Systems", Springer 2005, ch. 3, eqs. 3.3 and 3.17 with one mode distribution per step);
the adjoint (observability-Gramian) form of the averaged output power is theirs too (ch. 4,
the H2 norm's Gramians).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import schur
from scipy.sparse.linalg import LinearOperator, gmres

from platoonlab.analysis.peaks import Peak, hinf, log_grid
from platoonlab.analysis.sampled_model import (
    Layout,
    SampledSpec,
    Timing,
    arrivals,
    lift,
    step_matrices,
)
from platoonlab.errors import AnalysisError

F = npt.NDArray[np.float64]
C = npt.NDArray[np.complex128]

OMEGA_LOW = 1e-3  # lowest frequency of the sweep [rad/s], as the sampled ratios'
PER_DECADE = 60  # grid density of the sweep [points/decade]
GMRES_RTOL = 1e-10  # relative residual of the adjoint fixed points [-]
GMRES_RESTART = 80  # Krylov vectors between restarts [-]
GMRES_MAXITER = 50  # restarts [-]


@dataclass(frozen=True)
class ForcedJump:
    """The whole lifted loop (leader included) as a jump system with its input.

    ``a0[k]``: ``A_k`` with every packet of step k lost; ``d[k]``: ``(link, D_{k,l})`` for
    the links due at step k; ``b[k]``: ``B_k``; ``c``: the outputs of
    :class:`~platoonlab.analysis.sampled_model.Lifted` (positions, then spacing errors).
    """

    spec: SampledSpec
    timing: Timing
    layout: Layout
    a0: F  # (L, nx, nx)
    d: tuple[tuple[tuple[int, F], ...], ...]
    b: F  # (L, nx)
    c: F  # (2N - 1, nx)

    @property
    def followers(self) -> npt.NDArray[np.int64]:
        return self.layout.follower_block()

    @property
    def nyquist(self) -> float:
        """π / T_H [rad/s]: the top of the sweep."""
        return math.pi / self.timing.hyperperiod


def forced_jump(spec: SampledSpec) -> ForcedJump:
    """:class:`ForcedJump` of ``spec`` on the full grid (lossy continuous links: dt)."""
    lf = lift(spec, fine_links=True)
    t, lay = lf.timing, lf.layout
    none = np.zeros(len(spec.links), dtype=np.bool_)
    a0 = np.empty_like(lf.a)
    ds = []
    for phase in range(t.steps):
        a0[phase] = step_matrices(spec, t, lay, phase, received=none)[0]
        step = []
        for m in np.flatnonzero(arrivals(spec, t, phase)):
            only = none.copy()
            only[m] = True
            step.append((int(m), step_matrices(spec, t, lay, phase, received=only)[0] - a0[phase]))
        ds.append(tuple(step))
    return ForcedJump(spec=spec, timing=t, layout=lay, a0=a0, d=tuple(ds), b=lf.b, c=lf.c)


def mean_matrices(fj: ForcedJump, loss: npt.ArrayLike) -> F:
    """``Ā_k = A_k(0) + Σ_l (1 - q_l) D_{k,l}`` for every step, shape (L, nx, nx)."""
    q = np.asarray(loss, dtype=np.float64)
    out = fj.a0.copy()
    for k, step in enumerate(fj.d):
        for m, d in step:
            out[k] += (1.0 - q[m]) * d
    return out


def monodromy_schur(abar: F) -> tuple[C, C]:
    """``(T, Q)`` of the complex Schur form ``Φ̄ = Q T Q^H`` of ``Φ̄ = Ā_{L-1} ... Ā_0``."""
    phi = np.eye(abar.shape[1])
    for a in abar:
        phi = a @ phi
    t, q = schur(phi, output="complex")
    return t, q


def mean_response(
    fj: ForcedJump, abar: F, omega: npt.ArrayLike, schur_tq: tuple[C, C] | None = None
) -> C:
    """``ξ_φ(ω)`` of the mean's steady response to ``w_k = e^{jωt_k}``, shape (W, L, nx).

    ``(I - z^{-L} Φ̄) ξ_0 = g`` is solved on the complex Schur form ``Φ̄ = Q T Q^H`` (once),
    by back substitution vectorised over the frequencies, as
    :meth:`platoonlab.analysis.sampled_response.Harmonic.outputs` does.
    """
    w = np.atleast_1d(np.asarray(omega, dtype=np.float64)).ravel()
    steps, nx = fj.b.shape
    t, qs = monodromy_schur(abar) if schur_tq is None else schur_tq
    zinv = np.exp(-1j * w * fj.timing.base)
    g = np.zeros((w.size, nx), dtype=np.complex128)
    for k in range(steps):
        g = zinv[:, None] * (g @ abar[k].T + fj.b[k][None, :])
    zl = zinv**steps
    r = (g @ qs.conj()).T  # Q^H g, (nx, W)
    y = np.zeros_like(r)
    for i in range(nx - 1, -1, -1):
        acc = t[i, i + 1 :] @ y[i + 1 :] if i + 1 < nx else 0.0
        y[i] = (r[i] + zl * acc) / (1.0 - zl * t[i, i])
    xi = (qs @ y).T  # (W, nx)
    out = np.empty((w.size, steps, nx), dtype=np.complex128)
    for k in range(steps):
        out[:, k] = xi
        xi = zinv[:, None] * (xi @ abar[k].T + fj.b[k][None, :])
    return out


@dataclass(frozen=True)
class Adjoint:
    """The loss-dependent, ω-free part of the averaged powers: ``V_{o,φ}`` per output."""

    fj: ForcedJump
    abar: F  # (L, nx, nx)
    var: F  # (links,): q (1 - q)
    v: F  # (L, O, nf, nf)
    schur_tq: tuple[C, C]  # Φ̄ = Q T Q^H


def _dual_step(abar_f: F, terms: list[tuple[float, F]], x: F) -> F:
    """𝓛*(X) = Ā^T X Ā + Σ v D^T X D, batched over the leading axis of ``x``."""
    out = abar_f.T @ x @ abar_f
    for var, d in terms:
        out = out + var * (d.T @ x @ d)
    return out


def adjoint(fj: ForcedJump, loss: npt.ArrayLike) -> Adjoint:
    """Solve the periodic dual recursions for every output (see the module docstring)."""
    q = np.asarray(loss, dtype=np.float64)
    var = q * (1.0 - q)
    abar = mean_matrices(fj, q)
    fol = fj.followers
    ix = np.ix_(fol, fol)
    steps = fj.timing.steps
    duals = []
    for k in range(steps):
        terms = [(float(var[m]), d[ix]) for m, d in fj.d[k] if var[m] > 0.0]
        duals.append((abar[k][ix], terms))
    cf = fj.c[:, fol]
    cmat = cf[:, :, None] * cf[:, None, :]  # (O, nf, nf)
    nf = fol.size

    def dual(k: int, x: F) -> F:
        a, terms = duals[k % steps]
        return _dual_step(a, terms, x)

    # U_{L-1} = C, U_m = C + 𝓛*_{m+1}(U_{m+1}): the part of V_0 without the wrap.
    u = cmat.copy()
    for m in range(steps - 2, -1, -1):
        u = cmat + dual(m + 1, u)

    def wrap(x: F) -> F:
        """𝓜* = 𝓛*_1 ∘ ... ∘ 𝓛*_{L-1} ∘ 𝓛*_0."""
        y = dual(0, x)
        for k in range(steps - 1, 0, -1):
            y = dual(k, y)
        return y

    op = LinearOperator(
        (nf * nf, nf * nf),
        matvec=lambda vec: vec - wrap(np.asarray(vec).reshape(nf, nf)).reshape(-1),
        dtype=np.float64,
    )
    v0 = np.empty_like(cmat)
    for o in range(cmat.shape[0]):
        rhs = u[o].reshape(-1)
        if not np.any(rhs):
            v0[o] = 0.0
            continue
        sol, info = gmres(
            op,
            rhs,
            x0=rhs,
            rtol=GMRES_RTOL,
            atol=0.0,
            restart=GMRES_RESTART,
            maxiter=GMRES_MAXITER,
        )
        if info != 0:
            raise AnalysisError(
                f"the mean-square gains' fixed point did not converge (GMRES {info});"
                " the loop is too close to its mean-square boundary"
            )
        x = sol.reshape(nf, nf)
        v0[o] = 0.5 * (x + x.T)
    v = np.empty((steps, *cmat.shape))
    v[0] = v0
    if steps > 1:
        v[steps - 1] = cmat + dual(0, v0)
        for m in range(steps - 2, 0, -1):
            v[m] = cmat + dual(m + 1, v[m + 1])
    return Adjoint(fj=fj, abar=abar, var=var, v=v, schur_tq=monodromy_schur(abar))


def powers(adj: Adjoint, omega: npt.ArrayLike) -> F:
    """``P_o(ω)``: the time-averaged second moment of every output per unit input
    amplitude, shape (W, O) (outputs as :attr:`ForcedJump.c`)."""
    fj = adj.fj
    xi = mean_response(fj, adj.abar, omega, adj.schur_tq)  # (W, L, nx)
    fol = fj.followers
    steps = fj.timing.steps
    mean = 0.5 * np.mean(np.abs(xi @ fj.c.T) ** 2, axis=1)  # (W, O)
    fluct = np.zeros_like(mean)
    for k in range(steps):
        for m, d in fj.d[k]:
            if adj.var[m] <= 0.0:
                continue
            dd = xi[:, k] @ d[fol].T  # (W, nf)
            vd = np.matmul(dd[None], adj.v[k].transpose(0, 2, 1))  # (O, W, nf)
            quad = np.sum(vd * dd.conj()[None], axis=-1).real.T  # d^H V d, (W, O)
            fluct += 0.5 * adj.var[m] * quad
    out: F = mean + fluct / steps
    return out


@dataclass(frozen=True)
class GainPeaks:
    """Sup over (0, π/T_H) of the mean-square gains and where each is reached [rad/s]."""

    position: Peak  # P_i/P_{i-1}, i = 1..N-1
    spacing: Peak  # E_i/E_{i-1}, i = 2..N-1


def gains(adj: Adjoint, omega: npt.ArrayLike) -> tuple[F, F]:
    """``(position, spacing)`` mean-square gains at ``omega``: shapes (W, N-1), (W, N-2)."""
    n = adj.fj.spec.n
    p = powers(adj, omega)
    pos, err = p[:, :n], p[:, n:]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sqrt(pos[:, 1:] / pos[:, :-1]), np.sqrt(err[:, 1:] / err[:, :-1])


def gain_peaks(adj: Adjoint) -> GainPeaks:
    """Peaks of the mean-square gains: a log grid up to just below π/T_H, golden refinement
    (:func:`platoonlab.analysis.peaks.hinf`); each distinct ω is evaluated once."""
    n = adj.fj.spec.n
    top = adj.fj.nyquist * (1.0 - 1e-6)
    grid = log_grid(lo=min(OMEGA_LOW, top / 10.0), hi=top, per_decade=PER_DECADE)
    seen: dict[float, tuple[F, F]] = {}

    def pick(w: F, which: int) -> F:
        flat = w.ravel()
        new = np.unique(flat[[float(x) not in seen for x in flat]])
        if new.size:
            pos, err = gains(adj, new)
            for j, x in enumerate(new):
                seen[float(x)] = (pos[j], err[j])
        rows = np.repeat(np.arange(w.shape[0]), w.shape[1])
        vals = [seen[float(x)][which][r] for x, r in zip(flat, rows, strict=True)]
        return np.asarray(vals, dtype=np.float64).reshape(w.shape)

    position = hinf(lambda w: pick(w, 0), (n - 1,), grid=grid)
    if n >= 3:
        spacing = hinf(lambda w: pick(w, 1), (n - 2,), grid=grid)
    else:
        spacing = Peak(norm=np.zeros(0), omega=np.zeros(0))
    return GainPeaks(position=position, spacing=spacing)
