"""The lockstep kernel: blocks of :data:`BLOCK` runs advanced together, run index innermost.

The common case of a batch (the linear law of eq. ``control_input_with_uniform_delay``,
continuous links with Bernoulli or no loss, control and low-level loop every step, no
fallback timeout) is stepped here instead of run by run in :mod:`platoonlab.sim.kernel`:
every per-vehicle state is a row of :data:`BLOCK` lanes, one per run, so that LLVM turns
the per-vehicle arithmetic into vector instructions across runs. Per run every operation
is the one of :func:`platoonlab.sim.kernel._run_one` (over the stages of
:mod:`platoonlab.step`), in the same order (no fused
multiply-adds: Numba compiles without fast-math), and branches are replaced by selects of
values computed both ways, so the results equal the run-by-run kernel's to the last bit.
The step order is the one described in :mod:`platoonlab.step.pipeline`. A last, partial block
is padded with copies of its last run, whose results are not written.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
from numba.core.compiler import Compiler

from platoonlab import sensors
from platoonlab.comms import kernel as ch
from platoonlab.comms import rng
from platoonlab.control.linear import linear_law
from platoonlab.jit import njit
from platoonlab.sim.kernel import (
    CACC,
    LEADER,
    M_AMAX,
    M_EMAX,
    M_ESQ,
    M_FBN,
    M_FBT,
    M_GAP,
    M_JERK,
    STOPPED,
    KernelOut,
    KernelPlan,
)

BLOCK = 64
"""Runs per block (lanes). Measured with ``bench/bench_sim.py``: 16 lanes give about 0.6 of
the speed of 64, 128 the same as 64, 256 less (the block's history no longer fits L2)."""

MIN_RUNS = BLOCK // 2
"""The engine picks this kernel for batches of at least this many runs: a block computes
all its lanes, so a smaller batch is faster run by run."""

_EPS = 1e-9  # tolerance of tick comparisons, in units of dt (as in the run-by-run kernel)


def fits(law: Any, plan: KernelPlan) -> bool:
    """Whether the batch of ``plan`` with controller ``law`` is the lockstep kernel's case:
    the linear law, continuous links (no ``comms.rate``), Bernoulli or no loss, no
    ``controller.rate``, no ``comms.timeout``, no safety supervisor, no ``[[faults]]`` and
    no gap check. Sensor noise,
    ``delay_own_state``, ``comms.stale``, limits, different gains, delays and τ per run are
    all allowed."""
    rows = plan.links
    return bool(
        law is linear_law
        and plan.params.shape[2] >= 3
        and not (plan.ctrl_period != 0.0).any()
        and not (plan.ll_period != 0.0).any()
        and not (rows[:, :, ch.BEACON] != 0.0).any()
        and not (rows[:, :, ch.LMODEL] != 0.0).any()
        and np.isposinf(plan.timeout).all()
        and not plan.safety
        and not plan.faulty
        and not plan.gap_check
    )


@njit(cache=True)
def run_lockstep(kp: KernelPlan, out: KernelOut) -> None:
    """Step every run of ``kp`` (a batch that :func:`fits`) block by block into ``out``."""
    runs = kp.seeds.shape[0]
    lanes = np.zeros(BLOCK, dtype=np.int64)
    for r0 in range(0, runs, BLOCK):
        for b in range(BLOCK):
            lanes[b] = min(r0 + b, runs - 1)
        _run_block(kp, out, lanes, min(BLOCK, runs - r0))


class _NoAlias(Compiler):
    """Numba's compiler with every array argument marked ``noalias`` (LLVM), so that loops
    over lanes vectorise without runtime overlap checks (Numba has the flag but no option
    for it). Sound here: every array handed to :func:`_time_loop` that it writes is a
    distinct allocation, passed once; arrays it only reads may share memory."""

    def __init__(
        self,
        typingctx: Any,
        targetctx: Any,
        library: Any,
        args: Any,
        return_type: Any,
        flags: Any,
        locals: Any,
    ) -> None:
        flags = flags.copy()
        flags.noalias = True
        super().__init__(  # type: ignore[no-untyped-call]
            typingctx, targetctx, library, args, return_type, flags, locals
        )


class Lanes(NamedTuple):
    """The per-run values of one block, lane index last (W = :data:`BLOCK`)."""

    seed: Any  # (W,) uint64
    own_delay: Any  # (W,) [s]
    own_q: Any  # (W,)
    du_max: Any  # (W,) [m/s^2]
    brake_t: Any  # (W,) [s]
    brake_u: Any  # (W,) [m/s^2]
    u0_row: Any  # (W,)
    s_bias: Any  # (W,) speed sensor bias [m/s]
    s_std: Any  # (W,) [m/s]
    a_bias: Any  # (W,) acceleration sensor bias [m/s^2]
    a_std: Any  # (W,) [m/s^2]
    coef: Any  # (7, N, W)
    own_coef: Any  # (7, N, W)
    gain: Any  # (3, N, W) kp, kv, ka
    headway: Any  # (N, W) [s]
    standstill: Any  # (N, W) [m]
    length: Any  # (N, W) [m]
    acc_lo: Any  # (N, W) [m/s^2]
    acc_hi: Any  # (N, W) [m/s^2]
    vmax: Any  # (N, W) [m/s]
    allow_rev: Any  # (N, W)
    p_init: Any  # (N, W) [m]
    v_init: Any  # (N, W) [m/s]
    l_coef: Any  # (7, Lk, W)
    l_q: Any  # (Lk, W)
    l_delay: Any  # (Lk, W) [s]
    l_loss: Any  # (Lk, W)
    l_key: Any  # (Lk, W) uint64


class State(NamedTuple):
    """The state of one block's runs, one array per quantity (rows (N, W) or (Lk, W))."""

    p: Any
    v: Any
    a: Any
    stopped: Any
    mv: Any
    ma: Any
    u_hl: Any
    u_ll: Any
    h_p: Any  # history ring (ring, N, W): position, measured speed, acceleration, command
    h_v: Any
    h_a: Any
    h_u: Any
    rx_p: Any  # held data per link
    rx_v: Any
    rx_a: Any
    rx_u: Any
    rx_ts: Any
    vp: Any  # the law's view
    vv: Any
    va: Any
    m_emax: Any  # metrics (N, W)
    m_esq: Any
    m_gap: Any
    m_jerk: Any
    m_amax: Any
    desired: Any  # (W,) scratch
    total: Any
    hs: Any
    leader_done: Any  # (W,)
    alive: Any
    hit: Any
    done: Any
    coll_t: Any
    coll_i: Any
    known: Any  # (N,) shared by the lanes: the law's known set is the same in every run


@njit(cache=True)
def _lanes(kp: KernelPlan, lanes: Any) -> Lanes:
    n = kp.p_init.shape[1]
    n_links = kp.link_src.shape[0]
    w = BLOCK
    ln = Lanes(
        np.zeros(w, dtype=np.uint64),
        np.zeros(w),
        np.zeros(w, dtype=np.int64),
        np.zeros(w),
        np.zeros(w),
        np.zeros(w),
        np.zeros(w, dtype=np.int64),
        np.zeros(w),
        np.zeros(w),
        np.zeros(w),
        np.zeros(w),
        np.zeros((7, n, w)),
        np.zeros((7, n, w)),
        np.zeros((3, n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w), dtype=np.bool_),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((7, n_links, w)),
        np.zeros((n_links, w), dtype=np.int64),
        np.zeros((n_links, w)),
        np.zeros((n_links, w)),
        np.zeros((n_links, w), dtype=np.uint64),
    )
    for b in range(w):
        r = lanes[b]
        ln.seed[b] = kp.seeds[r]
        ln.own_delay[b] = kp.own_delay[r]
        ln.own_q[b] = kp.own_q[r]
        ln.du_max[b] = kp.du_max[r]
        ln.brake_t[b] = kp.brake_t[r]
        ln.brake_u[b] = kp.brake_u[r]
        ln.u0_row[b] = kp.u0_row[r]
        ln.s_bias[b] = kp.sensors[r, sensors.SPEED]
        ln.s_std[b] = kp.sensors[r, sensors.SPEED + 1]
        ln.a_bias[b] = kp.sensors[r, sensors.ACCEL]
        ln.a_std[b] = kp.sensors[r, sensors.ACCEL + 1]
        for i in range(n):
            for m in range(7):
                ln.coef[m, i, b] = kp.coef[r, i, m]
                ln.own_coef[m, i, b] = kp.own_coef[r, i, m]
            for m in range(3):
                ln.gain[m, i, b] = kp.params[r, i, m]
            ln.headway[i, b] = kp.headway[r, i]
            ln.standstill[i, b] = kp.standstill[r, i]
            ln.length[i, b] = kp.length[r, i]
            ln.acc_lo[i, b] = kp.acc_lo[r, i]
            ln.acc_hi[i, b] = kp.acc_hi[r, i]
            ln.vmax[i, b] = kp.vmax[r, i]
            ln.allow_rev[i, b] = kp.allow_rev[r, i]
            ln.p_init[i, b] = kp.p_init[r, i]
            ln.v_init[i, b] = kp.v_init[r, i]
        for lk in range(n_links):
            for m in range(7):
                ln.l_coef[m, lk, b] = kp.l_coef[r, lk, m]
            ln.l_q[lk, b] = kp.l_q[r, lk]
            ln.l_delay[lk, b] = kp.links[r, lk, ch.DELAY]
            ln.l_loss[lk, b] = kp.links[r, lk, ch.LOSS]
            ln.l_key[lk, b] = ch.loss_key(ln.seed[b], lk)
    return ln


@njit(cache=True)
def _state(kp: KernelPlan, ln: Lanes) -> State:
    n = kp.p_init.shape[1]
    n_links = kp.link_src.shape[0]
    ring = kp.ring
    w = BLOCK
    st = State(
        ln.p_init.copy(),
        ln.v_init.copy(),
        np.zeros((n, w)),
        np.zeros((n, w), dtype=np.bool_),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((ring, n, w)),
        np.zeros((ring, n, w)),
        np.zeros((ring, n, w)),
        np.zeros((ring, n, w)),
        np.zeros((n_links, w)),
        np.zeros((n_links, w)),
        np.zeros((n_links, w)),
        np.zeros((n_links, w)),
        np.zeros((n_links, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.full((n, w), np.inf),
        np.zeros((n, w)),
        np.zeros((n, w)),
        np.zeros(w),
        np.zeros(w),
        np.zeros(w, dtype=np.int64),
        np.zeros(w, dtype=np.bool_),
        np.ones(w, dtype=np.bool_),
        np.zeros(w, dtype=np.bool_),
        np.full(w, kp.n_steps + 1, dtype=np.int64),
        np.full(w, np.nan),
        np.full(w, -1, dtype=np.int64),
        np.zeros(n, dtype=np.bool_),
    )
    for i in range(n):
        for b in range(w):
            st.stopped[i, b] = st.v[i, b] <= 0.0 and not ln.allow_rev[i, b]
    for lk in range(n_links):
        j = kp.link_src[lk]
        for b in range(w):
            st.rx_p[lk, b] = st.p[j, b]
            st.rx_v[lk, b] = st.v[j, b]
    return st


@njit(cache=True)
def _run_block(kp: KernelPlan, out: KernelOut, lanes: Any, used: int) -> None:
    ln = _lanes(kp, lanes)
    st = _state(kp, ln)
    noisy_block = False
    for b in range(BLOCK):
        noisy_block = noisy_block or ln.s_std[b] > 0.0 or ln.a_std[b] > 0.0
    _time_loop(kp, out, lanes, ln, st, noisy_block)
    n = kp.p_init.shape[1]
    for b in range(used):
        r = lanes[b]
        for i in range(n):
            met = out.metrics[r, i]
            met[M_EMAX] = st.m_emax[i, b]
            met[M_ESQ] = st.m_esq[i, b]
            met[M_GAP] = st.m_gap[i, b]
            met[M_JERK] = st.m_jerk[i, b] / kp.dt
            met[M_FBT] = 0.0
            met[M_FBN] = 0.0
            met[M_AMAX] = st.m_amax[i, b]
        out.done[r] = st.done[b]
        out.coll_t[r] = st.coll_t[b]
        out.coll_i[r] = st.coll_i[b]


@njit(cache=True, pipeline_class=_NoAlias)
def _time_loop(
    kp: KernelPlan, out: KernelOut, lanes: Any, ln: Lanes, st: State, noisy_block: bool
) -> None:
    n = kp.p_init.shape[1]
    n_links = kp.link_src.shape[0]
    dt = kp.dt
    ring = kp.ring
    keep = out.keep
    predict = kp.predict
    delay_own = kp.delay_own
    link_src = kp.link_src
    rx_start = kp.rx_start
    u0 = kp.u0
    w = BLOCK
    (seed, own_delay, own_q, du_max, brake_t, brake_u, u0_row) = ln[:7]
    (s_bias, s_std, a_bias, a_std, coef, own_coef, gain) = ln[7:14]
    (headway, standstill, length, acc_lo, acc_hi, vmax, allow_rev) = ln[14:21]
    (p_init, v_init, l_coef, l_q, l_delay, l_loss, l_key) = ln[21:28]
    (p, v, a, stopped, mv, ma, u_hl, u_ll) = st[:8]
    (h_p, h_v, h_a, h_u, rx_p, rx_v, rx_a, rx_u, rx_ts) = st[8:17]
    (vp, vv, va, m_emax, m_esq, m_gap, m_jerk, m_amax) = st[17:25]
    (desired, total, hs, leader_done, alive, hit, done, coll_t, coll_i, known) = st[25:35]

    # lanes that share their delays read the history at one slot
    l_same = np.ones(n_links, dtype=np.bool_)
    for lk in range(n_links):
        for b in range(w):
            l_same[lk] = l_same[lk] and l_q[lk, b] == l_q[lk, 0]
    own_same = True
    for b in range(w):
        own_same = own_same and own_q[b] == own_q[0]

    slot = ring - 1
    for k in range(kp.n_steps + 1):
        t = k * dt
        slot = slot + 1 if slot + 1 < ring else 0
        # 1. measure, store in the history
        for i in range(n):
            for b in range(w):
                mv[i, b] = v[i, b] + s_bias[b]
                ma[i, b] = a[i, b] + a_bias[b]
        if noisy_block:
            for i in range(n):
                for b in range(w):
                    mv[i, b] = sensors.noisy(
                        v[i, b], s_bias[b], s_std[b], sensors.SPEED, seed[b], i, k
                    )
                    ma[i, b] = sensors.noisy(
                        a[i, b], a_bias[b], a_std[b], sensors.ACCEL, seed[b], i, k
                    )
        for i in range(n):
            for b in range(w):
                h_p[slot, i, b] = p[i, b]
                h_v[slot, i, b] = mv[i, b]
                h_a[slot, i, b] = ma[i, b]
                h_u[slot, i, b] = u_ll[i, b]

        # 2. communicate: the sender's state Δ ago unless this step's sample is lost
        for lk in range(n_links):
            j = link_src[lk]
            if l_same[lk]:  # one delay in the whole block: one history slot, no gather
                q = l_q[lk, 0]
                h = slot - q if slot >= q else slot - q + ring
                early = k - q < 0
                for b in range(w):
                    lost = rng.uniform_keyed(l_key[lk, b], k) < l_loss[lk, b]
                    ts = t - l_delay[lk, b]
                    hp = h_p[h, j, b]
                    hv = h_v[h, j, b]
                    ha = h_a[h, j, b]
                    hu = h_u[h, j, b]
                    s0 = hp + l_coef[4, lk, b] * hv + l_coef[5, lk, b] * ha + l_coef[6, lk, b] * hu
                    s1 = hv + l_coef[2, lk, b] * ha + l_coef[3, lk, b] * hu
                    s2 = l_coef[0, lk, b] * ha + l_coef[1, lk, b] * hu
                    e0 = p_init[j, b] + v_init[j, b] * ts
                    n0 = e0 if early else s0
                    n1 = v_init[j, b] if early else s1
                    n2 = 0.0 if early else s2
                    n3 = 0.0 if early else hu
                    rx_p[lk, b] = rx_p[lk, b] if lost else n0
                    rx_v[lk, b] = rx_v[lk, b] if lost else n1
                    rx_a[lk, b] = rx_a[lk, b] if lost else n2
                    rx_u[lk, b] = rx_u[lk, b] if lost else n3
                    rx_ts[lk, b] = rx_ts[lk, b] if lost else ts
            else:
                for b in range(w):
                    q = l_q[lk, b]
                    hs[b] = slot - q if slot >= q else slot - q + ring
                for b in range(w):
                    early = k - l_q[lk, b] < 0
                    lost = rng.uniform_keyed(l_key[lk, b], k) < l_loss[lk, b]
                    ts = t - l_delay[lk, b]
                    hp = h_p[hs[b], j, b]
                    hv = h_v[hs[b], j, b]
                    ha = h_a[hs[b], j, b]
                    hu = h_u[hs[b], j, b]
                    s0 = hp + l_coef[4, lk, b] * hv + l_coef[5, lk, b] * ha + l_coef[6, lk, b] * hu
                    s1 = hv + l_coef[2, lk, b] * ha + l_coef[3, lk, b] * hu
                    s2 = l_coef[0, lk, b] * ha + l_coef[1, lk, b] * hu
                    e0 = p_init[j, b] + v_init[j, b] * ts
                    n0 = e0 if early else s0
                    n1 = v_init[j, b] if early else s1
                    n2 = 0.0 if early else s2
                    n3 = 0.0 if early else hu
                    rx_p[lk, b] = rx_p[lk, b] if lost else n0
                    rx_v[lk, b] = rx_v[lk, b] if lost else n1
                    rx_a[lk, b] = rx_a[lk, b] if lost else n2
                    rx_u[lk, b] = rx_u[lk, b] if lost else n3
                    rx_ts[lk, b] = rx_ts[lk, b] if lost else ts

        # 3. leader command (with brake-to-stop), then the followers' laws
        for b in range(w):
            braking = t >= brake_t[b] - _EPS * dt
            leader_done[b] = leader_done[b] or (braking and stopped[0, b])
            u_brake = 0.0 if leader_done[b] else brake_u[b]
            u_hl[0, b] = u_brake if braking else u0[u0_row[b], k]
        for i in range(1, n):
            if delay_own:
                if own_same:
                    q = own_q[0]
                    h = slot - q if slot >= q else slot - q + ring
                    early = k - q < 0
                    for b in range(w):
                        ts = t - own_delay[b]
                        hp = h_p[h, i, b]
                        hv = h_v[h, i, b]
                        ha = h_a[h, i, b]
                        hu = h_u[h, i, b]
                        s0 = (
                            hp
                            + own_coef[4, i, b] * hv
                            + own_coef[5, i, b] * ha
                            + own_coef[6, i, b] * hu
                        )
                        s1 = hv + own_coef[2, i, b] * ha + own_coef[3, i, b] * hu
                        s2 = own_coef[0, i, b] * ha + own_coef[1, i, b] * hu
                        e0 = p_init[i, b] + v_init[i, b] * ts
                        vp[i, b] = e0 if early else s0
                        vv[i, b] = v_init[i, b] if early else s1
                        va[i, b] = 0.0 if early else s2
                else:
                    for b in range(w):
                        q = own_q[b]
                        hs[b] = slot - q if slot >= q else slot - q + ring
                    for b in range(w):
                        early = k - own_q[b] < 0
                        ts = t - own_delay[b]
                        hp = h_p[hs[b], i, b]
                        hv = h_v[hs[b], i, b]
                        ha = h_a[hs[b], i, b]
                        hu = h_u[hs[b], i, b]
                        s0 = (
                            hp
                            + own_coef[4, i, b] * hv
                            + own_coef[5, i, b] * ha
                            + own_coef[6, i, b] * hu
                        )
                        s1 = hv + own_coef[2, i, b] * ha + own_coef[3, i, b] * hu
                        s2 = own_coef[0, i, b] * ha + own_coef[1, i, b] * hu
                        e0 = p_init[i, b] + v_init[i, b] * ts
                        vp[i, b] = e0 if early else s0
                        vv[i, b] = v_init[i, b] if early else s1
                        va[i, b] = 0.0 if early else s2
            else:
                for b in range(w):
                    vp[i, b] = p[i, b]
                    vv[i, b] = mv[i, b]
                    va[i, b] = ma[i, b]
            first = rx_start[i]
            last = rx_start[i + 1]
            for lk in range(first, last):
                j = link_src[lk]
                if predict:
                    # to the own entries' time t - horizon, never backwards
                    # (platoonlab.step.stages.neighbour_view)
                    for b in range(w):
                        h = max(t - rx_ts[lk, b] - (own_delay[b] if delay_own else 0.0), 0.0)
                        vp[j, b] = rx_p[lk, b] + rx_v[lk, b] * h + 0.5 * rx_a[lk, b] * h * h
                        vv[j, b] = rx_v[lk, b] + rx_a[lk, b] * h
                        va[j, b] = rx_a[lk, b]
                else:
                    for b in range(w):
                        vp[j, b] = rx_p[lk, b]
                        vv[j, b] = rx_v[lk, b]
                        va[j, b] = rx_a[lk, b]
                known[j] = True
            known[i] = True
            # the linear law (platoonlab.control.linear.linear_law), lane by lane
            for b in range(w):
                total[b] = 0.0
            for lk in range(first, last):
                j = link_src[lk]
                for b in range(w):
                    desired[b] = 0.0
                lo, hi = (j + 1, i + 1) if j < i else (i + 1, j + 1)
                for kk in range(lo, hi):
                    src = kk if known[kk] else i
                    for b in range(w):
                        desired[b] += headway[kk, b] * vv[src, b] + standstill[kk, b]
                lo, hi = (j, i) if j < i else (i, j)
                for m in range(lo, hi):
                    for b in range(w):
                        desired[b] += length[m, b]
                if j < i:
                    for b in range(w):
                        pos_err = vp[i, b] - vp[j, b] + desired[b]
                        total[b] += (
                            gain[0, i, b] * pos_err
                            + gain[1, i, b] * (vv[i, b] - vv[j, b])
                            + gain[2, i, b] * (va[i, b] - va[j, b])
                        )
                else:
                    for b in range(w):
                        pos_err = vp[i, b] - vp[j, b] - desired[b]
                        total[b] += (
                            gain[0, i, b] * pos_err
                            + gain[1, i, b] * (vv[i, b] - vv[j, b])
                            + gain[2, i, b] * (va[i, b] - va[j, b])
                        )
            for b in range(w):
                u_hl[i, b] = -total[b]
            for lk in range(first, last):
                known[link_src[lk]] = False
            known[i] = False

        # 4. low-level loop (platoonlab.model.limits.limit_command)
        for i in range(n):
            for b in range(w):
                u = u_hl[i, b]
                up = u_ll[i, b] + du_max[b]
                down = u_ll[i, b] - du_max[b]
                u = up if u > up else (down if u < down else u)
                u = acc_hi[i, b] if u > acc_hi[i, b] else (acc_lo[i, b] if u < acc_lo[i, b] else u)
                u_ll[i, b] = u

        # 5. record, metrics, collisions, advance
        for b in range(w):
            hit[b] = False
        for i in range(n):
            for b in range(w):
                m_amax[i, b] = max(m_amax[i, b], abs(a[i, b])) if alive[b] else m_amax[i, b]
            if i > 0:
                for b in range(w):
                    gap = p[i - 1, b] - p[i, b] - length[i - 1, b]
                    e = gap - (headway[i, b] * v[i, b] + standstill[i, b])
                    ok = alive[b]
                    m_emax[i, b] = max(m_emax[i, b], abs(e)) if ok else m_emax[i, b]
                    m_esq[i, b] = m_esq[i, b] + e * e if ok else m_esq[i, b]
                    m_gap[i, b] = min(m_gap[i, b], gap) if ok else m_gap[i, b]
                    hit[b] = hit[b] or (ok and gap <= 0.0)
                for b in range(w):
                    first_hit = (
                        alive[b]
                        and p[i - 1, b] - p[i, b] - length[i - 1, b] <= 0.0
                        and math.isnan(coll_t[b])
                    )
                    coll_t[b] = t if first_hit else coll_t[b]
                    coll_i[b] = i if first_hit else coll_i[b]
        if keep:
            for b in range(lanes.shape[0]):
                if alive[b] and (b == 0 or lanes[b] != lanes[b - 1]):
                    r = lanes[b]
                    for i in range(n):
                        out.p[r, k, i] = p[i, b]
                        out.v[r, k, i] = v[i, b]
                        out.a[r, k, i] = a[i, b]
                        out.u[r, k, i] = u_ll[i, b]
                        mode = LEADER if i == 0 else (STOPPED if stopped[i, b] else CACC)
                        out.mode[r, k, i] = mode
        if kp.stop_on_collision:
            live = 0
            for b in range(w):
                if alive[b] and hit[b]:
                    alive[b] = False
                    done[b] = k + 1
                live += alive[b]
            if live == 0:
                break
        if k == kp.n_steps:
            break
        for i in range(n):
            for b in range(w):
                # platoonlab.model.limits.advance_c with selects for its branches
                pv, vv_, av, u, was = (p[i, b], v[i, b], a[i, b], u_ll[i, b], stopped[i, b])
                mx = vmax[i, b]
                rev_ok = allow_rev[i, b]
                u = 0.0 if (vv_ >= mx and u > 0.0) else u
                held = was and not rev_ok and u <= 0.0
                p_new = pv + coef[4, i, b] * vv_ + coef[5, i, b] * av + coef[6, i, b] * u
                v_new = vv_ + coef[2, i, b] * av + coef[3, i, b] * u
                a_new = coef[0, i, b] * av + coef[1, i, b] * u
                over = v_new > mx
                v_new = mx if over else v_new
                a_new = min(a_new, 0.0) if over else a_new
                rev = not rev_ok and v_new < 0.0
                p_out = pv if held else (max(p_new, pv) if rev else p_new)
                stop = held or rev
                a_out = 0.0 if stop else a_new
                p[i, b] = p_out
                v[i, b] = 0.0 if stop else v_new
                a[i, b] = a_out
                stopped[i, b] = stop
                h_u[slot, i, b] = u
                jerk = max(m_jerk[i, b], abs(a_out - av))
                m_jerk[i, b] = jerk if alive[b] else m_jerk[i, b]
