"""The discrete-time counterpart of the robust-delay test, on the simulator's lifted loop.

:mod:`platoonlab.analysis.sampled_model` writes the kernel's sampled loop exactly (ticks,
hold, ZOH, beacons with the nominal delay). Jitter changes only WHICH packet a beacon link
holds: at base step k the receiver's law reads the packet of send tick ``k - a_k`` instead
of the nominal ``k - a0_k``. With the packet's total delay in ``[Δ + lo, Δ + hi]`` (the
jitter's bounds, :func:`platoonlab.analysis.robust_delay_loop.jitter_bounds`) it arrives
``c ∈ [c_lo, c_hi]`` base steps after its tick (``c = ceil(ceil(delay / dt - EPS) / b)``,
the kernel's rounding, as :func:`~platoonlab.analysis.sampled_model.beacon_steps`), so the
held tick ``s_k = k - a_k`` lies between ``s_hi(k)``, the newest tick ``<= k - c_hi``, and
``s_lo(k)``, the newest ``<= k - c_lo`` (an exact per-phase interval, no beacon period
added).

The operator. With ``Q_m(k)`` the law's combination of the sender's packet at step k
(its p, v, a and held command, weighted by the receiver's coefficients) and
``ΔQ_m(k) = Q_m(k) - Q_m(k - 1)``, the read changes by
``w_k = Q(s_k) - Q(s0_k) = ±Σ ΔQ`` over at most ``W = max_k (s_lo(k) - s_hi(k))`` steps,
so ``|w_k|^2 <= W Σ_{(s_hi(k), s_lo(k)]} |ΔQ|^2`` (Cauchy-Schwarz); a step m' lies in that
window for at most ``c_hi - c_lo`` values of k (the windows slide with k). Hence

    ||w||_{ℓ2} <= γ ||ΔQ||_{ℓ2},   γ = sqrt(W (c_hi - c_lo))

for any per-packet pattern, the discrete analogue of Kao and Rantzer's bound (Automatica
43(6), 2007, with the summation ``1/(1 - z^{-1})`` in place of ``1/s``; the same
Cauchy-Schwarz argument as Kao and Lincoln, "Simple stability criteria for systems with
time-varying delays", Automatica 40(8), 2004, for a sampled delay).

The loop. ``w_m`` enters receiver i's high-level command at its controller ticks (the
law's output moves by ``w``), ``ΔQ_m`` is read from the lifted state (the sender's plant,
its held low-level command and two history samples); on the followers' block (the leader's
is autonomous) over the hyperperiod of L base steps this is an LTI system
``T(z) = D + C (z I - Φ)^{-1} B`` from the L samples of every w to the L samples of every
ΔQ (Φ the followers' monodromy). The diagonal operator is L2-bounded per link, so a
scaling constant over each link's L samples commutes with it, and as in
:mod:`platoonlab.analysis.robust_gain` ``ρ(N Γ) < 1`` with ``N_ml = sup_θ σ̄(T_ml(e^{jθ}))``
(the L x L blocks) certifies: SUFFICIENT only. The sup is taken on a grid of θ in [0, π]
(T is real) with the angles of Φ's eigenvalues added.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.linalg import schur

from platoonlab.analysis.robust_delay_loop import jitter_bounds
from platoonlab.analysis.sampled_model import (
    Layout,
    SampledSpec,
    Timing,
    beacon_age,
    beacon_steps,
    history_needed,
    spec_of,
    step_matrices,
    timing,
)
from platoonlab.comms.channel import LinkParams
from platoonlab.config import Config
from platoonlab.control.linearization import SIGNALS
from platoonlab.errors import AnalysisError
from platoonlab.model.lag import coefficient_vector
from platoonlab.step.stages import EPS

F = npt.NDArray[np.float64]
C = npt.NDArray[np.complex128]

THETAS = 721  # grid of θ in [0, π] [-]
MAX_BLOCK_STATES = 1500  # followers' states the frequency sweep takes [-]
SEARCH_STEPS = 500  # fine steps the certified bound is searched over past the nominal [-]
STABLE_TOL = 1e-9  # ρ(Φ) must be <= 1 - STABLE_TOL [-]
CHUNK_ENTRIES = 2_000_000  # complex entries of one chunk of back substitutions [-]


@dataclass(frozen=True)
class LiftedLoop:
    """The lifted ``T`` seen by the jittered links between followers (module docstring)."""

    spec: SampledSpec
    timing: Timing
    links: tuple[int, ...]  # indices into spec.links
    lo: tuple[float, ...]  # each link's lowest total delay [s]
    norm: F  # (K, K): N_ml
    radius: float  # ρ of the followers' monodromy

    def steps(self, delay: float) -> int:
        """``c``: base steps from a send tick to the arrival of a packet of ``delay`` [s]."""
        return beacon_steps(max(0.0, delay), self.timing)

    def gammas(self, his: tuple[float, ...]) -> F:
        """γ of every block for the links' highest total delays ``his`` [s]."""
        t = self.timing
        out = []
        for m, lo, hi in zip(self.links, self.lo, his, strict=True):
            c_lo, c_hi = self.steps(lo), self.steps(hi)
            width = max(
                beacon_age(t, m, k, c_hi) - beacon_age(t, m, k, c_lo)
                for k in range(t.steps)
                if t.ctrl[k]
            )
            out.append(math.sqrt(max(width, 0) * max(c_hi - c_lo, 0)))
        return np.array(out)

    def gain(self, his: tuple[float, ...]) -> float:
        """``ρ(N Γ)``: below 1 certifies."""
        m = self.norm * self.gammas(his)[None, :]
        return float(np.max(np.abs(np.linalg.eigvals(m)))) if m.size else 0.0


def _rows(spec: SampledSpec, t: Timing, lay: Layout, m: int, phase: int) -> tuple[F, F]:
    """Injection ``e`` (nx,) of link m's read change into ``x_{k+1}`` at ``phase`` and the
    output row ``ΔQ_m`` (nx,) on ``x_k``."""
    lk = spec.links[m]
    i, j = lk.receiver, lk.sender
    e = np.zeros(lay.size)
    if t.ctrl[phase]:
        g = spec.gain
        e[lay.uhl(i)] = g
        if t.ll[phase]:
            zoh = coefficient_vector(spec.tau[i], t.base)
            e[lay.plant(i, 0)] = zoh[6] * g
            e[lay.plant(i, 1)] = zoh[3] * g
            e[lay.plant(i, 2)] = zoh[1] * g
            e[lay.ull(i)] = g
            e[lay.hist_at(1, i, 3)] = g
    coef = spec.rows[i - 1]
    out = np.zeros(lay.size)
    for c, sig in enumerate(SIGNALS):
        k = coef[sig].get(j, 0.0)
        if c < 3:
            out[lay.plant(j, c)] += k
            out[lay.hist_at(1, j, c)] -= k
        else:
            out[lay.ull(j)] += k
            out[lay.hist_at(2, j, 3)] -= k
    return e, out


def lifted_loop(config: Config) -> LiftedLoop:
    """The lifted loop of ``config`` and its block peaks; raises
    :class:`~platoonlab.errors.AnalysisError` with the reason when it does not apply."""
    spec = spec_of(config)
    if spec.predict:
        raise AnalysisError('comms.stale = "predict": an extrapolated packet is not a delay')
    links, los = [], []
    for m, lk in enumerate(spec.links):
        jit = LinkParams.between(config.comms, lk.sender, lk.receiver).jitter
        if lk.sender == 0 or not lk.beacon or jit is None:
            continue
        lo, _, _ = jitter_bounds(jit)
        links.append(m)
        los.append(lk.delay + lo)
    if not links:
        raise AnalysisError("no jitter on a link between followers: the sampled loop is exact")
    t = timing(spec)
    lay = Layout(n=spec.n, links=len(spec.links), hist=max(2, history_needed(spec, t)))
    fol = lay.follower_block()
    if fol.size > MAX_BLOCK_STATES:
        raise AnalysisError(
            f"the lifted loop has {fol.size} follower states, more than {MAX_BLOCK_STATES}"
        )
    big_l, nk = t.steps, len(links)
    a = []
    e = np.zeros((big_l, fol.size, nk))
    out = np.zeros((big_l, nk, fol.size))
    for k in range(big_l):
        a.append(step_matrices(spec, t, lay, k)[0][np.ix_(fol, fol)])
        for col, m in enumerate(links):
            ek, ck = _rows(spec, t, lay, m, k)
            e[k, :, col], out[k, col] = ek[fol], ck[fol]
    # lifting: x_{N+1} = Φ x_N + Σ_j Φ_{L<-j+1} E_j w_j ; z_k = C_k Φ_{k<-0} x_N + Σ_{j<k} ...
    nf = fol.size
    fwd = [np.eye(nf)]  # Φ_{k<-0}
    for k in range(big_l):
        fwd.append(a[k] @ fwd[-1])
    phi = fwd[-1]
    radius = float(np.max(np.abs(np.linalg.eigvals(phi)))) if nf else 0.0
    b_l = np.zeros((nf, big_l, nk))
    c_l = np.zeros((big_l, nk, nf))
    d_l = np.zeros((big_l, nk, big_l, nk))
    for j in range(big_l):
        prop = e[j]  # state at j + 1 from w_j
        for k in range(j + 1, big_l):
            d_l[k, :, j, :] = out[k] @ prop
            prop = a[k] @ prop
        b_l[:, j, :] = prop
    for k in range(big_l):
        c_l[k] = out[k] @ fwd[k]
    norm = np.full((nk, nk), math.inf)
    if radius <= 1.0 - STABLE_TOL:
        norm = _block_peaks(phi, b_l, c_l, d_l)
    return LiftedLoop(spec, t, tuple(links), tuple(los), norm, radius)


def _block_peaks(phi: F, b_l: F, c_l: F, d_l: F) -> F:
    """``N_ml = sup_θ σ̄`` of the L x L blocks of ``T(e^{jθ})``. Through the complex Schur
    form ``Φ = U S U^H`` (S triangular; stable where Φ is defective, as the history's shift
    registers make it), every θ of a chunk is one back substitution, done for the whole
    chunk at once."""
    big_l, nk, nf = c_l.shape
    tri, u = schur(phi.astype(np.complex128), output="complex")
    bm = u.conj().T @ b_l.reshape(nf, big_l * nk)
    cm = c_l.reshape(big_l * nk, nf) @ u
    d = d_l.reshape(big_l * nk, big_l * nk)
    angles = np.abs(np.angle(np.diag(tri)))
    theta = np.unique(np.concatenate([np.linspace(0, np.pi, THETAS), angles]))
    chunk = max(1, CHUNK_ENTRIES // max(1, nf * bm.shape[1]))
    peak = np.zeros((nk, nk))
    for start in range(0, theta.size, chunk):
        z = np.exp(1j * theta[start : start + chunk])
        x = np.zeros((z.size, nf, bm.shape[1]), dtype=np.complex128)
        for i in range(nf - 1, -1, -1):  # (z I - S) x = bm, S upper triangular
            acc = bm[i] + np.einsum("j,tjm->tm", tri[i, i + 1 :], x[:, i + 1 :, :])
            x[:, i, :] = acc / (z - tri[i, i])[:, None]
        tm = d + np.einsum("mn,tnk->tmk", cm, x)
        blocks = tm.reshape(-1, big_l, nk, big_l, nk).transpose(0, 2, 4, 1, 3)
        peak = np.maximum(peak, np.linalg.norm(blocks, ord=2, axis=(3, 4)).max(axis=0))
    return peak


@dataclass(frozen=True)
class LiftedVerdict:
    """The discrete-time test at the config's bounds and its largest certified delay."""

    certified: bool
    gain: float  # ρ(N Γ) [-]
    certified_delta_max: float | None  # largest common highest total delay [s]
    searched_to: float  # [s]

    def to_dict(self) -> dict[str, object]:
        return {
            "applies": True,
            "certified": self.certified,
            "scaled_gain": self.gain if math.isfinite(self.gain) else None,
            "certified_delta_max": self.certified_delta_max,
            "searched_to": self.searched_to,
        }


def lifted_verdict(config: Config) -> LiftedVerdict:
    """The discrete-time robust-delay test of ``config`` (module docstring). Not certified
    when a packet's age can reach ``comms.timeout`` (the fallback would run); losses are
    left out, as in :mod:`platoonlab.analysis.robust_delay`."""
    loop = lifted_loop(config)
    his = []
    for m in loop.links:
        lk = loop.spec.links[m]
        _, hi, _ = jitter_bounds(LinkParams.between(config.comms, lk.sender, lk.receiver).jitter)
        his.append(lk.delay + hi)
    g = loop.gain(tuple(his)) if loop.radius <= 1.0 - STABLE_TOL else math.inf
    dt = config.sim.dt
    start = max(loop.spec.links[m].delay for m in loop.links)
    cert: float | None = None
    top = start + SEARCH_STEPS * dt
    if math.isfinite(g):
        first = math.ceil(start / dt - EPS)
        for steps in range(first, first + SEARCH_STEPS + 1):
            if loop.gain((steps * dt,) * len(loop.links)) >= 1.0:
                break
            cert = steps * dt
    timeout = config.comms.timeout
    t = loop.timing
    oldest = (
        max(
            beacon_age(t, m, k, loop.steps(hi))
            for m, hi in zip(loop.links, his, strict=True)
            for k in range(t.steps)
        )
        * t.base
    )
    fallback = timeout is not None and oldest >= timeout
    return LiftedVerdict(
        certified=g < 1.0 and not fallback, gain=g, certified_delta_max=cert, searched_to=top
    )
