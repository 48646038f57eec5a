"""The compiled time loop: many runs of one platoon structure, stepped run by run.

Per step ``k`` (``t_k = k dt``), for each run:

1. measure: speed and acceleration through the sensors, stored with the position in the
   history ring (what a vehicle uses for itself and broadcasts);
2. communicate: each link updates the state its receiver holds (continuous links: the
   sender's state exactly Δ ago unless this step's sample is lost; beacon links: send at
   the beacon period, deliver every packet that has arrived, keep the newest);
3. the leader's command u_0 (with brake-to-stop), then at each controller tick every
   follower's law on its view: own state (delayed by Δ when ``delay_own_state``), the held
   neighbour states (extrapolated when ``stale = predict``) and its range sensor; if any
   neighbour's data is older than ``timeout`` the fallback law runs on own sensors only;
4. the low-level loop at its ticks: jerk and acceleration limits on the held command;
5. record the state at ``t_k`` and the command held over ``[t_k, t_{k+1})``, accumulate the
   metrics, detect collisions (gap <= 0), then advance every vehicle by the exact ZOH step.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit, typeof, types
from numba.core.types import FunctionType

from platoonlab import sensors
from platoonlab.comms import kernel as ch
from platoonlab.model.limits import advance, limit_command

F = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

# Mode codes of SimulationResult.mode.
CACC, FALLBACK, STOPPED, LEADER = 0, 1, 2, 3

# Metric columns accumulated per run and vehicle.
METRICS = (
    "max_abs_spacing_error",  # [m]
    "sum_sq_spacing_error",  # Σ e² over samples [m²]
    "min_gap",  # [m]
    "max_abs_jerk",  # max |a_{k+1} - a_k| / dt [m/s^3]
    "fallback_time",  # [s]
    "fallback_episodes",  # count
    "max_abs_accel",  # [m/s^2]
)
M_EMAX, M_ESQ, M_GAP, M_JERK, M_FBT, M_FBN, M_AMAX = range(len(METRICS))

_EPS = 1e-9  # tolerance of tick comparisons, in units of dt

_f = types.float64
LAW_SIGNATURE = _f(
    types.int64,
    types.int64[:],
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    types.boolean[:],
    _f,
    _f,
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    _f[:],
    _f,
)
"""Numba signature of a controller law (see :func:`platoonlab.control.base.law_signature`)."""
LAW_TYPE = FunctionType(LAW_SIGNATURE)


class KernelPlan(NamedTuple):
    """Everything the kernel reads; shapes with R runs, N vehicles, Lk links, T + 1 samples."""

    link_src: Ints  # (Lk,) sender of each link, links sorted by receiver
    rx_start: Ints  # (N+1,) links of receiver i: rx_start[i]:rx_start[i+1]
    nbr_idx: Ints  # (Lk,) same as link_src: neighbours of i in that order
    fb_nbr: Ints  # (N,) the fallback's neighbour (predecessor)
    coef: F  # (R, N, 7) exact ZOH step coefficients over dt
    own_delay: F  # (R,) delay of the own states Δ [s] (when delay_own)
    own_q: Ints  # (R,) Δ = q dt - s
    own_coef: F  # (R, N, 7) coefficients over s
    links: F  # (R, Lk, 11) channel rows (platoonlab.comms.channel.COLUMNS)
    l_q: Ints  # (R, Lk)
    l_coef: F  # (R, Lk, 7)
    params: F  # (R, N, P) controller parameter vectors
    fb_params: F  # (R, N, Pf) fallback parameter vectors
    headway: F  # (R, N) [s]
    standstill: F  # (R, N) [m]
    length: F  # (R, N) [m]
    acc_lo: F  # (R, N) [m/s^2]
    acc_hi: F  # (R, N) [m/s^2]
    vmax: F  # (R, N) [m/s]
    allow_rev: B  # (R, N)
    du_max: F  # (R,) max change of the low-level output per tick [m/s^2]
    sensors: F  # (R, 6) platoonlab.sensors.COLUMNS
    timeout: F  # (R,) [s], inf for none
    u0: F  # (RL, T+1) leader command [m/s^2]
    u0_row: Ints  # (R,) row of u0 of each run
    brake_t: F  # (R,) [s], inf for none
    brake_u: F  # (R,) [m/s^2]
    p_init: F  # (R, N) [m]
    v_init: F  # (R, N) [m/s]
    seeds: npt.NDArray[np.uint64]  # (R,)
    ctrl_period: F  # (R,) [s], 0: every step
    ll_period: F  # (R,) [s], 0: every step
    dt: float
    n_steps: int
    stop_on_collision: bool
    delay_own: bool
    predict: bool
    mem_c: int
    mem_f: int
    ring: int
    cap: int


class KernelOut(NamedTuple):
    """What the kernel writes; trajectories only when ``keep`` (else their K is 1)."""

    p: F  # (R, K, N)
    v: F
    a: F
    u: F
    mode: npt.NDArray[np.int8]
    metrics: F  # (R, N, len(METRICS))
    done: Ints  # (R,) samples simulated (T + 1 unless stopped on a collision)
    coll_t: F  # (R,) first collision time [s], NaN if none
    coll_i: Ints  # (R,) first colliding vehicle, -1 if none
    keep: bool


@njit(cache=True)
def run_kernel(law: Any, fb_law: Any, kp: KernelPlan, out: KernelOut) -> None:
    """Step every run of ``kp`` with controller ``law`` and fallback ``fb_law``."""
    for r in range(kp.seeds.shape[0]):
        _run_one(law, fb_law, kp, out, r)


@njit(cache=True)
def _run_one(law: Any, fb_law: Any, kp: KernelPlan, out: KernelOut, r: int) -> None:
    n = kp.p_init.shape[1]
    n_links = kp.link_src.shape[0]
    dt = kp.dt
    seed = kp.seeds[r]
    sens = kp.sensors[r]
    rows = kp.links[r]
    headway = kp.headway[r]
    standstill = kp.standstill[r]
    length = kp.length[r]
    timeout = kp.timeout[r]
    own_delay = kp.own_delay[r]

    p = kp.p_init[r].copy()
    v = kp.v_init[r].copy()
    a = np.zeros(n)
    stopped = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        stopped[i] = v[i] <= 0.0 and not kp.allow_rev[r, i]
    mv = np.zeros(n)  # measured speed
    ma = np.zeros(n)  # measured acceleration
    hist = np.zeros((kp.ring, n, 4))
    u_hl = np.zeros(n)  # held high-level command
    u_ll = np.zeros(n)  # held low-level output
    fallback = np.zeros(n, dtype=np.bool_)
    mem = np.zeros((n, kp.mem_c))
    fmem = np.zeros((n, kp.mem_f))

    # Held data per link; at t = 0 every receiver knows its neighbours' initial state.
    rx = np.zeros((n_links, 4))
    rx_ts = np.zeros(n_links)
    rx_seq = np.full(n_links, -1, dtype=np.int64)
    for lk in range(n_links):
        j = kp.link_src[lk]
        rx[lk, 0] = p[j]
        rx[lk, 1] = v[j]
    bad = np.zeros(n_links, dtype=np.bool_)
    next_send = np.zeros(n_links)
    sent = np.zeros(n_links, dtype=np.int64)
    fly = np.zeros((n_links, kp.cap, 4))
    fly_ts = np.zeros((n_links, kp.cap))
    fly_arr = np.zeros((n_links, kp.cap))
    fly_seq = np.zeros((n_links, kp.cap), dtype=np.int64)
    fly_live = np.zeros((n_links, kp.cap), dtype=np.bool_)

    vp = np.zeros(n)
    vv = np.zeros(n)
    va = np.zeros(n)
    vu = np.zeros(n)
    known = np.zeros(n, dtype=np.bool_)
    tmp = np.zeros(4)
    tmp2 = np.zeros(4)

    met = out.metrics[r]
    for i in range(n):
        met[i, M_EMAX] = 0.0
        met[i, M_ESQ] = 0.0
        met[i, M_GAP] = np.inf
        met[i, M_JERK] = 0.0
        met[i, M_FBT] = 0.0
        met[i, M_FBN] = 0.0
        met[i, M_AMAX] = 0.0
    out.coll_t[r] = np.nan
    out.coll_i[r] = -1

    next_ctrl = 0.0
    next_ll = 0.0
    ctrl_period = kp.ctrl_period[r]
    ll_period = kp.ll_period[r]
    law_dt = ctrl_period if ctrl_period > 0.0 else dt
    du_max = kp.du_max[r]
    leader_done = False
    u0 = kp.u0[kp.u0_row[r]]
    done = kp.n_steps + 1

    for k in range(kp.n_steps + 1):
        t = k * dt
        slot = k % kp.ring
        # 1. measure, store in the history (u: last applied until this step's is known)
        for i in range(n):
            mv[i] = sensors.measure(v[i], sens, sensors.SPEED, seed, i, k)
            ma[i] = sensors.measure(a[i], sens, sensors.ACCEL, seed, i, k)
            hist[slot, i, 0] = p[i]
            hist[slot, i, 1] = mv[i]
            hist[slot, i, 2] = ma[i]
            hist[slot, i, 3] = u_ll[i]

        # 2. communicate
        for lk in range(n_links):
            j = kp.link_src[lk]
            row = rows[lk]
            if row[ch.BEACON] == 0.0:
                if not ch.draw_loss(row, bad, lk, seed, k):
                    ch.delayed_sample(
                        hist,
                        j,
                        k,
                        kp.l_q[r, lk],
                        kp.l_coef[r, lk],
                        t - row[ch.DELAY],
                        kp.p_init[r, j],
                        kp.v_init[r, j],
                        tmp,
                    )
                    rx[lk, :] = tmp
                    rx_ts[lk] = t - row[ch.DELAY]
                continue
            if t >= next_send[lk] - _EPS * dt:
                seq = sent[lk]
                sent[lk] += 1
                next_send[lk] += row[ch.PERIOD]
                if not ch.draw_loss(row, bad, lk, seed, seq):
                    s = seq % kp.cap
                    fly[lk, s, 0] = p[j]
                    fly[lk, s, 1] = mv[j]
                    fly[lk, s, 2] = ma[j]
                    fly[lk, s, 3] = u_ll[j]
                    fly_ts[lk, s] = t
                    fly_arr[lk, s] = t + ch.draw_delay(row, lk, seed, seq)
                    fly_seq[lk, s] = seq
                    fly_live[lk, s] = True
            for s in range(kp.cap):
                if fly_live[lk, s] and fly_arr[lk, s] <= t + _EPS * dt:
                    fly_live[lk, s] = False
                    if fly_seq[lk, s] > rx_seq[lk]:
                        rx_seq[lk] = fly_seq[lk, s]
                        rx[lk, :] = fly[lk, s, :]
                        rx_ts[lk] = fly_ts[lk, s]

        # 3. leader command, then the followers' laws at controller ticks
        if t >= kp.brake_t[r] - _EPS * dt:
            if stopped[0]:
                leader_done = True
            u_hl[0] = 0.0 if leader_done else kp.brake_u[r]
        else:
            u_hl[0] = u0[k]
        tick = ctrl_period == 0.0 or t >= next_ctrl - _EPS * dt
        if tick and ctrl_period > 0.0:
            next_ctrl += ctrl_period
        for i in range(1, n):
            if not tick:
                break
            if kp.delay_own:
                ch.delayed_sample(
                    hist,
                    i,
                    k,
                    kp.own_q[r],
                    kp.own_coef[r, i],
                    t - own_delay,
                    kp.p_init[r, i],
                    kp.v_init[r, i],
                    tmp,
                )
                vp[i] = tmp[0]
                vv[i] = tmp[1]
                va[i] = tmp[2]
            else:
                vp[i] = p[i]
                vv[i] = mv[i]
                va[i] = ma[i]
            vu[i] = u_hl[i]
            stale = False
            for lk in range(kp.rx_start[i], kp.rx_start[i + 1]):
                j = kp.link_src[lk]
                age = t - rx_ts[lk]
                if age > timeout:
                    stale = True
                if kp.predict:
                    ch.predict(rx[lk], age, tmp2)
                else:
                    tmp2[:] = rx[lk]
                vp[j] = tmp2[0]
                vv[j] = tmp2[1]
                va[j] = tmp2[2]
                vu[j] = tmp2[3]
                known[j] = True
            known[i] = True
            gap = p[i - 1] - p[i] - length[i - 1]
            gap_m = sensors.measure(gap, sens, sensors.GAP, seed, i, k)
            gap_rate = v[i - 1] - v[i]
            if stale:
                for lk in range(kp.rx_start[i], kp.rx_start[i + 1]):
                    known[kp.link_src[lk]] = False
                known[i] = True
                cmd = fb_law(
                    i,
                    kp.fb_nbr[i : i + 1],
                    vp,
                    vv,
                    va,
                    vu,
                    known,
                    gap_m,
                    gap_rate,
                    headway,
                    standstill,
                    length,
                    kp.fb_params[r, i],
                    fmem[i],
                    law_dt,
                )
            else:
                cmd = law(
                    i,
                    kp.nbr_idx[kp.rx_start[i] : kp.rx_start[i + 1]],
                    vp,
                    vv,
                    va,
                    vu,
                    known,
                    gap_m,
                    gap_rate,
                    headway,
                    standstill,
                    length,
                    kp.params[r, i],
                    mem[i],
                    law_dt,
                )
            for lk in range(kp.rx_start[i], kp.rx_start[i + 1]):
                known[kp.link_src[lk]] = False
            known[i] = False
            u_hl[i] = cmd
            if stale and not fallback[i]:
                met[i, M_FBN] += 1.0
            fallback[i] = stale

        # 4. low-level loop
        if ll_period == 0.0 or t >= next_ll - _EPS * dt:
            if ll_period > 0.0:
                next_ll += ll_period
            for i in range(n):
                u_ll[i] = limit_command(u_hl[i], u_ll[i], kp.acc_lo[r, i], kp.acc_hi[r, i], du_max)

        # 5. record, metrics, collisions, advance
        collided = False
        for i in range(n):
            if i == 0:
                mode = LEADER
            elif fallback[i]:
                mode = FALLBACK
                met[i, M_FBT] += dt
            elif stopped[i]:
                mode = STOPPED
            else:
                mode = CACC
            if out.keep:
                out.p[r, k, i] = p[i]
                out.v[r, k, i] = v[i]
                out.a[r, k, i] = a[i]
                out.u[r, k, i] = u_ll[i]
                out.mode[r, k, i] = mode
            met[i, M_AMAX] = max(met[i, M_AMAX], abs(a[i]))
            if i > 0:
                gap = p[i - 1] - p[i] - length[i - 1]
                e = gap - (headway[i] * v[i] + standstill[i])
                met[i, M_EMAX] = max(met[i, M_EMAX], abs(e))
                met[i, M_ESQ] += e * e
                met[i, M_GAP] = min(met[i, M_GAP], gap)
                if gap <= 0.0 and not collided and math.isnan(out.coll_t[r]):
                    out.coll_t[r] = t
                    out.coll_i[r] = i
                if gap <= 0.0:
                    collided = True
        if collided and kp.stop_on_collision:
            done = k + 1
            break
        if k == kp.n_steps:
            break
        for i in range(n):
            c = kp.coef[r, i]
            a_old = a[i]
            p[i], v[i], a[i], u_app, stopped[i] = advance(
                p[i], v[i], a[i], u_ll[i], c, kp.vmax[r, i], kp.allow_rev[r, i], stopped[i]
            )
            hist[slot, i, 3] = u_app
            met[i, M_JERK] = max(met[i, M_JERK], abs(a[i] - a_old) / dt)
    out.done[r] = done


def compiled(plan: KernelPlan, out: KernelOut) -> Any:
    """The kernel compiled for laws passed as first-class functions of :data:`LAW_TYPE`.

    Compiling for the law's *type* (its signature) rather than for each law object keeps
    one machine-code kernel for every controller, cached on disk across processes; a law
    (any ``@njit`` function) is compiled for :data:`LAW_SIGNATURE` when first passed.
    """
    sig = (LAW_TYPE, LAW_TYPE, typeof(plan), typeof(out))  # type: ignore[no-untyped-call]
    if sig not in run_kernel.overloads:
        run_kernel.compile(sig)
    return getattr(run_kernel.overloads[sig], "entry_point")  # noqa: B009
