"""The loop seen by the time-varying delays of the robust-delay test: its blocks and ``T(jω)``.

The verdict built on it is :mod:`platoonlab.analysis.robust_delay`.


The loop. The exact analysis closes ``M(s) P = b(s) P_0``, ``M = A + e^{-sΔ} B``
(:mod:`platoonlab.analysis.interconnection`): for a static law (constant coefficients,
``den = 1``) follower i's command is ``ℓ_i = L_i P`` and what it receives from follower j
is one scalar signal, ``q_ij = B_ij(s) P_j`` (the law's combination of j's p, v, a, u),
delayed by Δ. The simulator (:mod:`platoonlab.comms.channel`, :mod:`platoonlab.step`)
departs from that loop in two ways, both time-varying delays:

link ``j -> i``
    a beacon link holds the newest packet, the sample of j's state at its send time t_s, so
    the law reads ``q_ij(t - τ(t))`` with the age ``τ = t - t_s``. With a total packet delay
    in ``[Δ + lo, Δ + hi]`` (the jitter's bounds; kept >= 0) and send ticks at most T_s
    apart, at every step ``τ ∈ [max(0, Δ + lo), Δ + hi + T_s]``. The kernel delivers a
    packet at the first step with ``arrival <= t + EPS dt``, a delay rounded up to whole
    steps, ``D dt = ceil((Δ + hi) / dt) dt < Δ + hi + dt`` at most: the packet of the last
    send tick at or before ``t - D dt`` (ticks on the step grid, at most T_s apart, so that
    tick is after ``t - D dt - T_s``) has arrived, so ``τ <= D dt + T_s - dt < Δ + hi +
    T_s``; and none arrives early (``τ >= Δ + lo``). tests/analysis/test_robust_delay.py
    replays the kernel's rules and finds the ages within one dt of both ends. A link
    without beacons or jitter reads exactly ``t - Δ`` (no block).
command of follower i
    the law is evaluated at the controller ticks and the plant's input held (ZOH) between
    them, through the low-level loop: ``u_i(t) = ℓ_i(t - σ(t))`` with ``σ ∈ [0, σ_max)``,
    ``σ_max`` the longest gap between controller ticks (one step dt when no rate is set),
    plus that of the low-level ticks when they do not fall on the controller's. Sample and
    hold as a time-varying delay: Fridman, Seuret and Richard, "Robust sampled-data
    stabilization of linear systems: an input delay approach", Automatica 40(8), 2004;
    Mirkin, "Some remarks on the use of time-varying delay to model sample-and-hold
    circuits", IEEE TAC 52(6), 2007.

The hold composes with each term's delay into one time-varying delay per term of ℓ_i: a link
term is applied at age ``τ(t_c) + (t - t_c) ∈ [Δ_min, Δ_max + σ_max]``, the own states
(delayed by exactly ``comms.delay`` when ``delay_own_state``) at ``[Δ, Δ + σ_max]``, the
range sensor and undelayed own states at ``[0, σ_max]``: one block per term, each acting on
the derivative of its source (a separate block on the command would see the derivative of
a held, jumping signal, which has no L2 bound). Links from
the leader carry the exogenous P_0 and close no loop: they do not affect internal stability.

The operator. With the nominal delay Δ and ``τ(t) = Δ + τ̃(t)``, ``τ̃ ∈ [a, b]``
(``a <= 0 <= b``), ``q(t - τ) - q(t - Δ) = -∫_{t-τ(t)}^{t-Δ} q'(r) dr``: the operator
``Φ: q' ↦ q(t - τ(t)) - q(t - Δ)`` is causal (τ >= 0) and, by Cauchy-Schwarz
(``|∫_I f|^2 <= |I| ∫_I |f|^2``, each r counted for at most ``b - a`` values of t),

    ||Φ||_{L2} <= γ = sqrt(max(-a, b) (b - a))       (= b when a = 0)

with no bound on the rate of τ. For ``a = 0`` this is the lemma of Kao and Rantzer,
"Stability analysis of systems with uncertain time-varying delays", Automatica 43(6), 2007:
the operator ``v ↦ ∫_{t-τ(t)}^{t} v`` (``(e^{-sτ(t)} - 1) ∘ 1/s``) has L2 gain at most
``τ_max`` for any ``τ(t) ∈ [0, τ_max]`` (their bound ``1/sqrt(1 - d)`` for the plain delay
needs ``dτ/dt <= d < 1``, which per-packet jitter does not satisfy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.interconnection import Interconnection, build
from platoonlab.analysis.laws import linearization
from platoonlab.analysis.peaks import OMEGA_MAX, log_grid
from platoonlab.analysis.robust_gain import EntryPeaks, entry_peaks
from platoonlab.comms import models
from platoonlab.comms.channel import LinkParams
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

F = npt.NDArray[np.float64]
C = npt.NDArray[np.complex128]

OMEGA_LIMIT = 1e6  # "infinite" frequency of the high-frequency limit [rad/s]
LIMIT_PHASES = 360  # samples of e^{-jωΔ} on the unit circle at OMEGA_LIMIT
TICK_SLACK = 1e-6  # relative slack of a period in steps before rounding up [-]
LOWER_SIGN = {"uniform": 0.0, "exponential": 0.0, "normal": -1.0}
"""Registered jitter -> its lower bound as a multiple of its span (extra >= 0 for uniform
and exponential, symmetric for the normal); any other model is taken as ±span."""


def _gap(period: float, dt: float) -> float:
    """The longest time between two ticks of a loop of ``period`` on the step grid [s]."""
    return math.ceil(period / dt - TICK_SLACK) * dt


def gamma(lo: float, hi: float) -> float:
    """The L2 gain bound of ``q' ↦ q(t - Δ - τ̃(t)) - q(t - Δ)`` for ``τ̃ ∈ [lo, hi]`` [s]."""
    return math.sqrt(max(-lo, hi, 0.0) * max(hi - lo, 0.0))


@dataclass(frozen=True)
class Block:
    """One time-varying delay: a link ``sender -> receiver`` or a follower's command
    (``sender == receiver``), its delay relative to the nominal in ``[lo, hi]`` [s]."""

    kind: str  # "link" or "command"
    sender: int
    receiver: int
    lo: float
    hi: float

    @property
    def gamma(self) -> float:
        return gamma(self.lo, self.hi)


def jitter_bounds(jit: Any) -> tuple[float, float, str | None]:
    """``(lo, hi, note)`` of a jitter's extra delay [s] (0, 0 without jitter)."""
    if jit is None:
        return 0.0, 0.0, None
    name = models.jitter(jit.dist).name
    jm = models.jitter(jit.dist)
    span = float(jm.span(tuple(jm.pack(jit))))
    sign = LOWER_SIGN.get(name, -1.0)
    note = None
    if name in ("exponential", "normal"):
        note = f"jitter {name!r} is unbounded: its span {span:.4g} s (a high quantile) is used"
    elif name not in LOWER_SIGN:
        note = f"jitter {name!r}: its extra delay is taken in ±span = ±{span:.4g} s"
    return sign * span, span, note


@dataclass(frozen=True)
class Structure:
    """The blocks of one config and what the test needs from it."""

    ic: Interconnection
    links: tuple[Block, ...]  # follower -> follower links (bisected on)
    own: tuple[Block, ...]  # own delayed p, v, a (delay_own_state); used in the uniform mode
    commands: tuple[Block, ...]  # undelayed terms (range sensor, undelayed own states)
    hold: float  # σ_max of the commands [s]
    delay: float  # nominal Δ [s]
    delay_min: float  # smallest age of any link [s]
    delay_max: float  # largest age of any link [s]
    send_period: float  # the longest gap between beacons of a beacon link [s]; 0: none
    tau: F  # followers' lags [s]
    notes: tuple[str, ...]


def structure(config: Config) -> Structure:
    """The loop of ``config`` as seen by its time-varying delays (module docstring).

    Raises :class:`~platoonlab.errors.AnalysisError` with the reason when the test does
    not apply."""
    comms = config.comms
    if comms.stale == "predict":
        raise AnalysisError('comms.stale = "predict": an extrapolated packet is not a delay')
    dt = config.sim.dt
    for i in range(1, config.n):
        lin = linearization(config, i)
        coefs = [lin.p, lin.v, lin.a, lin.u]
        dynamic = lin.den != (1.0,) or any(len(c) > 1 for m in coefs for c in m.values())
        if dynamic or len(lin.gap) > 1 or len(lin.gap_rate) > 1:
            raise AnalysisError(
                f"vehicle {i}: a dynamic law (its coefficients filter after the delay)"
            )
        if lin.u.get(i):
            raise AnalysisError(f"vehicle {i}: the law reads its own held command")
    ic = build(config)
    notes: list[str] = []
    links: list[Block] = []
    ages: list[tuple[float, float]] = []
    send = 0.0
    for i in range(1, config.n):
        for j in config.topology.neighbors[i]:
            lp = LinkParams.between(comms, j, i)
            if not math.isclose(lp.delay, config.delay):
                raise AnalysisError(
                    f"link {j} -> {i}: delay {lp.delay:g} s differs from comms.delay"
                    f" {config.delay:g} s (one nominal Δ)"
                )
            lo, hi, note = jitter_bounds(lp.jitter)
            if note and note not in notes:
                notes.append(note)
            beacon = lp.rate is not None or lp.jitter is not None
            t_s = _gap(1.0 / lp.rate, dt) if lp.rate is not None else dt
            age_lo = max(0.0, config.delay + lo)
            age_hi = config.delay + hi + (t_s if beacon else 0.0)
            ages.append((age_lo, age_hi))
            if beacon:
                send = max(send, t_s)
            if j != 0 and np.any(ic.b[i - 1, j - 1] != 0):
                links.append(Block("link", j, i, age_lo - config.delay, age_hi - config.delay))
    ctrl = config.controller.rate
    if ctrl is None:
        hold = dt
    else:
        steps_c = math.ceil(1.0 / ctrl / dt - TICK_SLACK)
        steps_l = math.ceil(1.0 / config.lowlevel.rate / dt - TICK_SLACK)
        aligned = abs(ctrl / config.lowlevel.rate * round(config.lowlevel.rate / ctrl) - 1) < 1e-9
        hold = steps_c * dt + (0.0 if aligned or steps_l <= 1 else steps_l * dt)
    links = [replace(lk, hi=lk.hi + hold) for lk in links]
    own = tuple(
        Block("own", i, i, 0.0, hold)
        for i in range(1, config.n)
        if config.controller.delay_own_state and np.any(ic.b[i - 1, i - 1] != 0)
    )
    plant = np.zeros_like(ic.a)
    for m in range(ic.n):
        plant[m, m, 2:4] = [1.0, config.vehicles[m + 1].tau]
    commands = tuple(
        Block("undelayed", j + 1, i + 1, 0.0, hold)
        for i in range(ic.n)
        for j in range(ic.n)
        if np.any(ic.a[i, j] - plant[i, j] != 0)
    )
    tau = np.array([config.vehicles[i].tau for i in range(1, config.n)])
    return Structure(
        ic=ic,
        links=tuple(links),
        own=own,
        commands=commands,
        hold=hold,
        delay=config.delay,
        delay_min=min((a for a, _ in ages), default=config.delay),
        delay_max=max((b for _, b in ages), default=config.delay),
        send_period=send,
        tau=tau,
        notes=tuple(notes),
    )


# ------------------------------------------------------------------------ the loop
def transfer(st: Structure, omega: F, phase: C | None = None) -> C:
    """``T(jω)`` seen by the blocks (links, own states, undelayed terms), shape
    ``omega.shape + (K, K)``; ``phase`` overrides ``e^{-jωΔ}`` (the high-frequency limit).

    Block k is the term ``q_k = c_k(s) P_{j_k}`` of follower ``i_k``'s law (``c_k = B_ij``
    for a delayed term, ``A_ij`` less the plant for an undelayed one); its perturbation
    enters row ``i_k`` of ``M P = -E w``, and it acts on ``z_k = s e_k q_k`` with ``e_k``
    the nominal delay factor (1 when undelayed): ``T_kl = -s e_k c_k (M^{-1})_{j_k, i_l}``."""
    ic = st.ic
    blocks = (*st.links, *st.own, *st.commands)
    w = np.asarray(omega, dtype=np.float64)
    s = 1j * w
    e = ic.phase(w) if phase is None else phase
    a, b = ic.parts(w)
    minv = np.linalg.inv(a + e[..., None, None] * b)
    recv = np.array([blk.receiver - 1 for blk in blocks], dtype=np.int64)
    send = np.array([blk.sender - 1 for blk in blocks], dtype=np.int64)
    delayed = np.array([blk.kind != "undelayed" for blk in blocks])
    g = st.tau * s[..., None] ** 3 + s[..., None] ** 2  # (..., n): the plants
    undelayed = a[..., recv, send] - np.where(recv == send, g[..., send], 0.0)
    coef = np.where(delayed, e[..., None] * b[..., recv, send], undelayed) * s[..., None]
    rows = coef[..., :, None] * minv[..., send, :]  # (..., K, n)
    out: C = -rows[..., :, recv]
    return out


def _grid(st: Structure) -> F:
    lead = st.tau
    top = float(np.max((1.0 + np.abs(st.ic.b[:, :, -2]).sum(axis=1)) / lead))
    return log_grid(hi=max(OMEGA_MAX, 10.0 * top))


def _limit(st: Structure) -> C:
    theta = np.linspace(0.0, 2 * np.pi, LIMIT_PHASES, endpoint=False)
    return transfer(st, np.full(LIMIT_PHASES, OMEGA_LIMIT), np.exp(-1j * theta))


def gammas(st: Structure, link_hi: float | None, uniform: bool) -> F:
    """γ of every block (links, own states, commands); ``link_hi`` [s] overrides every
    follower link's largest age (and, ``uniform``, the own states')."""
    links, own = st.links, st.own
    if link_hi is not None:
        links = tuple(replace(lk, hi=link_hi - st.delay + st.hold) for lk in links)
        if uniform:
            low = st.delay_min - st.delay
            own = tuple(replace(b, lo=low, hi=link_hi - st.delay + st.hold) for b in own)
    return np.array([blk.gamma for blk in (*links, *own, *st.commands)])


def peaks(st: Structure) -> EntryPeaks:
    """The entry peaks ``N`` of the structure's ``T`` (:mod:`platoonlab.analysis.robust_gain`)."""
    k = len(st.links) + len(st.own) + len(st.commands)
    return entry_peaks(lambda w: transfer(st, w), k, _grid(st), _limit(st))


def small_gain(
    st: Structure,
    link_hi: float | None = None,
    uniform: bool = False,
    cache: EntryPeaks | None = None,
) -> float:
    """``ρ(N Γ)`` of ``st`` (< 1 certifies): its links' and commands' blocks (the simulated
    loop); ``link_hi`` [s] sets every follower link's largest age (the bisection);
    ``uniform`` varies the own delayed states with the links (the paper's uniform delay)."""
    n = peaks(st) if cache is None else cache
    return n.radius(gammas(st, link_hi, uniform))


def link_resonance(st: Structure, n: EntryPeaks) -> float | None:
    """The frequency [rad/s] of the largest weighted entry ``N_km γ_m`` over the link blocks
    m: where the loop the link delays see peaks (inf: the high-frequency limit); None
    without link blocks."""
    k = len(st.links)
    if k == 0:
        return None
    weighted = n.norm[:, :k] * gammas(st, None, False)[None, :k]
    row, col = np.unravel_index(int(np.argmax(weighted)), weighted.shape)
    return float(n.omega[row, col])
