"""The compiled time loop: many runs of one platoon structure, stepped run by run.

Per step ``k`` (``t_k = k dt``), for each run: steps 1-4 of
:mod:`platoonlab.step.pipeline` (measure and store, communicate, the leader's command and
the followers' laws at controller ticks, the low-level loop), then

5. record the state at ``t_k`` and the command held over ``[t_k, t_{k+1})``, accumulate the
   metrics, detect collisions (gap <= 0), then advance every vehicle by the exact ZOH step.

Steps 1-4 are written out here over arrays hoisted once per run, with the scalar stages of
:mod:`platoonlab.step.stages` (leader command, ticks, modes, limits) called as they are: the
shared :func:`~platoonlab.step.pipeline.control_step`, which SUMO runs, reads its arrays
from a state tuple at every step, and inlined here that cost 4.8x the kernel's time
(``bench/bench_step.py``: 11.2 s against 2.3 s for 200 runs; Numba keeps a reference-count
pair per array read from a tuple inside the time loop). So this loop is the specialised
copy of the pipeline, like the lockstep kernel, and
``tests/sim/test_pipeline.py`` holds both to the same results to the last bit on random
configs.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import typeof

from platoonlab import sensors
from platoonlab.comms import kernel as ch
from platoonlab.comms.models import LOSS_STATE
from platoonlab.control.linear import linear_law
from platoonlab.jit import njit
from platoonlab.model.limits import advance_c, limit_command
from platoonlab.sim.jitcache import ensure_compiled
from platoonlab.step import faults, gapcheck, stages
from platoonlab.step.laws import LAW_TYPE
from platoonlab.step.safety import supervise
from platoonlab.step.stages import mode_code
from platoonlab.step.views import part

F = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

# Mode codes of SimulationResult.mode (platoonlab.modes.VehicleMode), as plain ints that
# Numba folds into the kernels as compile-time constants.
CACC, FALLBACK, STOPPED, LEADER = stages.CACC, stages.FALLBACK, stages.STOPPED, stages.LEADER

# Metric columns accumulated per run and vehicle.
METRICS = (
    "max_abs_spacing_error",  # [m]
    "sum_sq_spacing_error",  # Σ e² over samples [m²]
    "min_gap",  # [m]
    "max_abs_jerk",  # max |a_{k+1} - a_k| / dt [m/s^3]
    "fallback_time",  # [s]
    "fallback_episodes",  # count
    "max_abs_accel",  # [m/s^2]
    "interventions",  # safety supervisor episodes (u != u_nominal), count
    "intervention_time",  # [s]
    "max_intervention",  # max |u_nominal - u| [m/s^2]
)
(M_EMAX, M_ESQ, M_GAP, M_JERK, M_FBT, M_FBN, M_AMAX, M_SFN, M_SFT, M_SFMAX) = range(len(METRICS))


class KernelPlan(NamedTuple):
    """Everything the kernel reads; shapes with R runs, N vehicles, Lk links, T + 1 samples."""

    link_src: Ints  # (Lk,) sender of each link, links sorted by receiver
    link_dst: Ints  # (Lk,) receiver of each link
    rx_start: Ints  # (N+1,) links of receiver i: rx_start[i]:rx_start[i+1]
    nbr_idx: Ints  # (Lk,) same as link_src: neighbours of i in that order
    fb_nbr: Ints  # (N,) the fallback's neighbour (predecessor)
    coef: F  # (R, N, 7) exact ZOH step coefficients over dt
    own_delay: F  # (R,) delay of the own states Δ [s] (when delay_own)
    own_q: Ints  # (R,) Δ = q dt - s
    own_coef: F  # (R, N, 7) coefficients over s
    links: F  # (R, Lk, C) channel rows (platoonlab.comms.channel.COLUMNS)
    loss_draws: tuple[Any, ...]  # the loss models' draws by code (comms.models.loss_draws)
    jitter_draws: tuple[Any, ...]  # the jitter draws by code - 1 (comms.models.jitter_draws)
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
    safety: bool  # the safety supervisor (platoonlab.step.safety) after every law
    sf: F  # (R, N, len(safety.COLUMNS)) its parameters
    pred_link: Ints  # (N,) the link from the predecessor, -1 if none
    faulty: bool  # some run has [[faults]] (platoonlab.step.faults)
    faults: F  # (R, F, 5) the injected faults, rows of kind 0 are padding
    gap_check: bool  # the redundant gap check (platoonlab.step.gapcheck) before every law
    gp: F  # (R, N, len(gapcheck.PARAMS)) its parameters
    maneuvers: bool  # [[maneuvers]]: only the stepped engine (platoonlab.sim.stepped) runs it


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
    du: F  # (R, K, N) u_nominal - u of the safety supervisor (K is 1 unless kept and on)
    gc: F  # (R, N, gapcheck.N_EVENTS) the gap check's detections (gapcheck.EVENTS)
    keep: bool


@njit(cache=True)
def run_kernel(law: Any, fb_law: Any, kp: KernelPlan, out: KernelOut) -> None:
    """Step every run of ``kp`` with controller ``law`` and fallback ``fb_law``."""
    for r in range(kp.seeds.shape[0]):
        _run_one(law, fb_law, kp, out, r)


@njit(cache=True)
def run_kernel_linear(fb_law: Any, kp: KernelPlan, out: KernelOut) -> None:
    """:func:`run_kernel` for the built-in linear law, called directly rather than through a
    first-class function (which Numba cannot inline): the same law and the same arithmetic,
    so the same results to the last bit, without the indirect call per vehicle and step."""
    for r in range(kp.seeds.shape[0]):
        _run_one(None, fb_law, kp, out, r)


@njit(cache=True)
def _run_one(law: Any, fb_law: Any, kp: KernelPlan, out: KernelOut, r: int) -> None:
    # The specialised copy of platoonlab.step.pipeline.control_step (steps 1-4) plus step 5;
    # see the module docstring for why, and tests/step for the bit-identical check.
    # Arrays of this run, hoisted out of the time loop (no views are made inside it).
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
    own_q = kp.own_q[r]
    own_coef = kp.own_coef[r]
    coef = kp.coef[r]
    l_q = kp.l_q[r]
    l_coef = kp.l_coef[r]
    link_src = kp.link_src
    link_dst = kp.link_dst
    rx_start = kp.rx_start
    nbr_idx = kp.nbr_idx
    fb_nbr = kp.fb_nbr
    params = kp.params[r]
    fb_params = kp.fb_params[r]
    acc_lo = kp.acc_lo[r]
    acc_hi = kp.acc_hi[r]
    vmax = kp.vmax[r]
    allow_rev = kp.allow_rev[r]
    p_init = kp.p_init[r]
    v_init = kp.v_init[r]
    ring = kp.ring
    cap = kp.cap
    keep = out.keep
    predict = kp.predict
    delay_own = kp.delay_own
    speed_bias, speed_std = sens[sensors.SPEED], sens[sensors.SPEED + 1]
    accel_bias, accel_std = sens[sensors.ACCEL], sens[sensors.ACCEL + 1]
    gap_bias, gap_std = sens[sensors.GAP], sens[sensors.GAP + 1]
    safety = kp.safety
    sf = kp.sf[r]
    pred_link = kp.pred_link
    keep_du = keep and safety
    faulty = kp.faulty
    fl = kp.faults[r]
    gcheck = kp.gap_check
    gp = kp.gp[r]
    gs = gapcheck.fresh_state(n)

    beacon = np.zeros(n_links, dtype=np.bool_)
    lossy = np.zeros(n_links, dtype=np.bool_)
    generic = np.zeros(n_links, dtype=np.bool_)  # a loss model other than Bernoulli
    l_delay = np.zeros(n_links)
    l_loss = np.zeros(n_links)
    l_key = np.zeros(n_links, dtype=np.uint64)  # the run's and link's loss stream, keyed once
    for lk in range(n_links):
        beacon[lk] = rows[lk, ch.BEACON] != 0.0
        generic[lk] = rows[lk, ch.LMODEL] != 0.0
        lossy[lk] = generic[lk] or rows[lk, ch.LOSS] > 0.0
        l_delay[lk] = rows[lk, ch.DELAY]
        l_loss[lk] = rows[lk, ch.LOSS]
        l_key[lk] = ch.loss_key(seed, lk)

    p = p_init.copy()
    v = v_init.copy()
    a = np.zeros(n)
    stopped = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        stopped[i] = v[i] <= 0.0 and not allow_rev[i]
    mv = np.zeros(n)  # measured speed
    ma = np.zeros(n)  # measured acceleration
    hist = np.zeros((ring, n, 4))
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
        j = link_src[lk]
        rx[lk, 0] = p[j]
        rx[lk, 1] = v[j]
    lstate = np.zeros((n_links, LOSS_STATE))  # the loss models' state per link
    next_send = np.zeros(n_links)
    sent = np.zeros(n_links, dtype=np.int64)
    fly = np.zeros((n_links, cap, 4))
    fly_ts = np.zeros((n_links, cap))
    fly_arr = np.zeros((n_links, cap))
    fly_seq = np.zeros((n_links, cap), dtype=np.int64)
    fly_live = np.zeros((n_links, cap), dtype=np.bool_)

    # The law gets its parameter vector and memory in scratch copies: making views of
    # params[i] and mem[i] at every call would cost two reference-count round trips.
    n_par = params.shape[1]
    n_fpar = fb_params.shape[1]
    pbuf = np.zeros(n_par)
    params_flat = params.reshape(n * n_par)
    fpbuf = np.zeros(n_fpar)
    mbuf = np.zeros(kp.mem_c)
    fmbuf = np.zeros(kp.mem_f)
    vp = np.zeros(n)
    vv = np.zeros(n)
    va = np.zeros(n)
    vu = np.zeros(n)
    known = np.zeros(n, dtype=np.bool_)
    dnom = np.zeros(n)  # u_nominal - u of the supervisor, held with the command
    acting = np.zeros(n, dtype=np.bool_)

    met = out.metrics[r]
    for i in range(n):
        met[i, M_EMAX] = 0.0
        met[i, M_ESQ] = 0.0
        met[i, M_GAP] = np.inf
        met[i, M_JERK] = 0.0
        met[i, M_FBT] = 0.0
        met[i, M_FBN] = 0.0
        met[i, M_AMAX] = 0.0
        met[i, M_SFN] = 0.0
        met[i, M_SFT] = 0.0
        met[i, M_SFMAX] = 0.0
    out.coll_t[r] = np.nan
    out.coll_i[r] = -1

    next_ctrl = 0.0
    next_ll = 0.0
    ctrl_period = kp.ctrl_period[r]
    ll_period = kp.ll_period[r]
    law_dt = ctrl_period if ctrl_period > 0.0 else dt
    horizon = own_delay if delay_own else 0.0  # predict to the own entries' time
    du_max = kp.du_max[r]
    brake_t = kp.brake_t[r]
    brake_u = kp.brake_u[r]
    leader_done = False
    u0 = kp.u0[kp.u0_row[r]]
    done = kp.n_steps + 1

    slot = ring - 1
    for k in range(kp.n_steps + 1):
        t = k * dt
        # slot of step k in the history ring (k % ring, without a division per read)
        slot = slot + 1 if slot + 1 < ring else 0
        # 1. measure, store in the history (u: last applied until this step's is known)
        for i in range(n):
            mv[i] = sensors.noisy(v[i], speed_bias, speed_std, sensors.SPEED, seed, i, k)
            ma[i] = sensors.noisy(a[i], accel_bias, accel_std, sensors.ACCEL, seed, i, k)
            hist[slot, i, 0] = p[i]
            hist[slot, i, 1] = mv[i]
            hist[slot, i, 2] = ma[i]
            hist[slot, i, 3] = u_ll[i]

        # 2. communicate
        for lk in range(n_links):
            j = link_src[lk]
            if not beacon[lk]:
                if lossy[lk]:
                    if generic[lk]:
                        lost = ch.packet_lost(
                            kp.loss_draws, rows[lk], lstate, lk, seed, k, p[j] - p[link_dst[lk]]
                        )
                    else:
                        lost = ch.bernoulli_loss_keyed(l_loss[lk], l_key[lk], k)
                    if lost:
                        continue
                # the sender's state Δ ago: stored sample of step k - q advanced by s
                ts = t - l_delay[lk]
                q = l_q[lk]
                if k - q < 0:
                    rx[lk, 0] = p_init[j] + v_init[j] * ts
                    rx[lk, 1] = v_init[j]
                    rx[lk, 2] = 0.0
                    rx[lk, 3] = 0.0
                else:
                    hs = slot - q if slot >= q else slot - q + ring  # (k - q) % ring
                    hp = hist[hs, j, 0]
                    hv = hist[hs, j, 1]
                    ha = hist[hs, j, 2]
                    hu = hist[hs, j, 3]
                    rx[lk, 0] = hp + l_coef[lk, 4] * hv + l_coef[lk, 5] * ha + l_coef[lk, 6] * hu
                    rx[lk, 1] = hv + l_coef[lk, 2] * ha + l_coef[lk, 3] * hu
                    rx[lk, 2] = l_coef[lk, 0] * ha + l_coef[lk, 1] * hu
                    rx[lk, 3] = hu
                rx_ts[lk] = ts
                continue
            if t >= next_send[lk] - stages.EPS * dt:
                seq = sent[lk]
                sent[lk] += 1
                next_send[lk] = stages.next_tick(next_send[lk], rows[lk, ch.PERIOD])
                if not ch.packet_lost(
                    kp.loss_draws, rows[lk], lstate, lk, seed, seq, p[j] - p[link_dst[lk]]
                ):
                    s = seq % cap
                    fly[lk, s, 0] = p[j]
                    fly[lk, s, 1] = mv[j]
                    fly[lk, s, 2] = ma[j]
                    fly[lk, s, 3] = u_ll[j]
                    fly_ts[lk, s] = t
                    fly_arr[lk, s] = t + ch.packet_delay(kp.jitter_draws, rows[lk], lk, seed, seq)
                    fly_seq[lk, s] = seq
                    fly_live[lk, s] = True
            for s in range(cap):
                if fly_live[lk, s] and fly_arr[lk, s] <= t + stages.EPS * dt:
                    fly_live[lk, s] = False
                    if fly_seq[lk, s] > rx_seq[lk]:
                        rx_seq[lk] = fly_seq[lk, s]
                        for m in range(4):
                            rx[lk, m] = fly[lk, s, m]
                        rx_ts[lk] = fly_ts[lk, s]

        # 3. leader command, then the followers' laws at controller ticks
        u_hl[0], leader_done = stages.leader_command(
            t, dt, brake_t, brake_u, stopped[0], leader_done, u0[k]
        )
        tick, next_ctrl = stages.due(t, next_ctrl, ctrl_period, dt)
        for i in range(1, n):
            if not tick:
                break
            if delay_own:
                ts = t - own_delay
                if k - own_q < 0:
                    vp[i] = p_init[i] + v_init[i] * ts
                    vv[i] = v_init[i]
                    va[i] = 0.0
                else:
                    hs = slot - own_q if slot >= own_q else slot - own_q + ring
                    hp = hist[hs, i, 0]
                    hv = hist[hs, i, 1]
                    ha = hist[hs, i, 2]
                    hu = hist[hs, i, 3]
                    vp[i] = hp + own_coef[i, 4] * hv + own_coef[i, 5] * ha + own_coef[i, 6] * hu
                    vv[i] = hv + own_coef[i, 2] * ha + own_coef[i, 3] * hu
                    va[i] = own_coef[i, 0] * ha + own_coef[i, 1] * hu
            else:
                vp[i] = p[i]
                vv[i] = mv[i]
                va[i] = ma[i]
            vu[i] = u_hl[i]
            stale = False
            first = rx_start[i]
            last = rx_start[i + 1]
            for lk in range(first, last):
                j = link_src[lk]
                age = t - rx_ts[lk]
                fresh = age <= timeout
                if not fresh:
                    stale = True
                if predict:
                    h = max(age - horizon, 0.0)
                    vp[j] = rx[lk, 0] + rx[lk, 1] * h + 0.5 * rx[lk, 2] * h * h
                    vv[j] = rx[lk, 1] + rx[lk, 2] * h
                else:
                    vp[j] = rx[lk, 0]
                    vv[j] = rx[lk, 1]
                va[j] = rx[lk, 2]
                vu[j] = rx[lk, 3]
                known[j] = fresh
            known[i] = True
            gap = p[i - 1] - p[i] - length[i - 1]
            gap_m = sensors.noisy(gap, gap_bias, gap_std, sensors.GAP, seed, i, k)
            gap_rate = v[i - 1] - v[i]
            plk = pred_link[i]
            off = 0.0
            if faulty:
                gap_m = faults.radar(fl, i, t, dt, gap_m, gs, gapcheck.HELD, seed, k)
                off = faults.v2v_offset(fl, i, t, dt)
                if plk >= 0:
                    vp[i - 1] += off
            if gcheck:
                b_gap, b_age = gapcheck.v2v_gap(rx, plk, t, rx_ts, off, p[i], length[i - 1])
                gap_m = gapcheck.check(i, gp, gs, t, law_dt, gap_m, b_gap, b_age, gap_rate)
                if math.isnan(gap_m):
                    gap_m = 0.0  # a safe stop: the law's command is discarded below
                elif plk >= 0 and gapcheck.v2v_condemned(gs, i):
                    vp[i - 1] = vp[i] + length[i - 1] + gap_m
            if stale:
                for lk in range(first, last):
                    known[link_src[lk]] = False
                known[i] = True
                vp[i] = p[i]
                vv[i] = mv[i]
                va[i] = ma[i]
                for m in range(n_fpar):
                    fpbuf[m] = fb_params[i, m]
                for m in range(kp.mem_f):
                    fmbuf[m] = fmem[i, m]
                cmd = fb_law(
                    i,
                    part(fb_nbr, i, i + 1),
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
                    fpbuf,
                    fmbuf,
                    law_dt,
                )
                for m in range(kp.mem_f):
                    fmem[i, m] = fmbuf[m]
            elif law is None:
                # the linear kernel (this branch is pruned at compile time in the generic
                # one): the law reads its gains in place and keeps no memory
                cmd = linear_law(
                    i,
                    part(nbr_idx, first, last),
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
                    part(params_flat, i * n_par, (i + 1) * n_par),
                    mbuf,
                    law_dt,
                )
            else:
                for m in range(n_par):
                    pbuf[m] = params[i, m]
                for m in range(kp.mem_c):
                    mbuf[m] = mem[i, m]
                cmd = law(
                    i,
                    part(nbr_idx, first, last),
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
                    pbuf,
                    mbuf,
                    law_dt,
                )
                for m in range(kp.mem_c):
                    mem[i, m] = mbuf[m]
            for lk in range(first, last):
                known[link_src[lk]] = False
            known[i] = False
            if safety:
                lk = pred_link[i]
                a_pred = rx[lk, 2] if lk >= 0 else np.nan
                age = t - rx_ts[lk] if lk >= 0 else np.inf
                u_safe = supervise(cmd, i, sf, gap_m, gap_rate, mv[i], ma[i], a_pred, age)
                dnom[i] = cmd - u_safe
                cmd = u_safe
            if gcheck and not math.isnan(gs[i, gapcheck.STOP_T]):
                cmd = -gp[i, gapcheck.DECEL]  # the gap check's safe stop
            u_hl[i] = cmd
            if stale and not fallback[i]:
                met[i, M_FBN] += 1.0
            fallback[i] = stale

        # 4. low-level loop
        tick_ll, next_ll = stages.due(t, next_ll, ll_period, dt)
        if tick_ll:
            for i in range(n):
                u_ll[i] = limit_command(u_hl[i], u_ll[i], acc_lo[i], acc_hi[i], du_max)

        # 5. record, metrics, collisions, advance
        collided = False
        for i in range(n):
            mode = mode_code(i, fallback[i], stopped[i])
            if mode == FALLBACK:
                met[i, M_FBT] += dt
            if keep:
                out.p[r, k, i] = p[i]
                out.v[r, k, i] = v[i]
                out.a[r, k, i] = a[i]
                out.u[r, k, i] = u_ll[i]
                out.mode[r, k, i] = mode
            met[i, M_AMAX] = max(met[i, M_AMAX], abs(a[i]))
            if safety:
                d_u = dnom[i]
                on = d_u != 0.0  # NaN (a non-finite law) counts
                if on:
                    if not acting[i]:
                        met[i, M_SFN] += 1.0
                    met[i, M_SFT] += dt
                    if abs(d_u) > met[i, M_SFMAX]:  # noqa: PLR1730 (max() of a NaN is not defined)
                        met[i, M_SFMAX] = abs(d_u)
                acting[i] = on
                if keep_du:
                    out.du[r, k, i] = d_u
            if i > 0:
                gap = p[i - 1] - p[i] - length[i - 1]
                e = gap - (headway[i] * v[i] + standstill[i])
                met[i, M_EMAX] = max(met[i, M_EMAX], abs(e))
                met[i, M_ESQ] += e * e
                met[i, M_GAP] = min(met[i, M_GAP], gap)
                if gap <= 0.0:
                    if not collided and math.isnan(out.coll_t[r]):
                        out.coll_t[r] = t
                        out.coll_i[r] = i
                    collided = True
        if collided and kp.stop_on_collision:
            done = k + 1
            break
        if k == kp.n_steps:
            break
        for i in range(n):
            a_old = a[i]
            p[i], v[i], a[i], u_app, stopped[i] = advance_c(
                p[i],
                v[i],
                a[i],
                u_ll[i],
                coef[i, 0],
                coef[i, 1],
                coef[i, 2],
                coef[i, 3],
                coef[i, 4],
                coef[i, 5],
                coef[i, 6],
                vmax[i],
                allow_rev[i],
                stopped[i],
            )
            hist[slot, i, 3] = u_app
            # max |a_{k+1} - a_k| here, divided by dt once at the end: x -> x / dt is
            # monotonic in floating point, so the result is the max of the quotients exactly
            met[i, M_JERK] = max(met[i, M_JERK], abs(a[i] - a_old))
    for i in range(n):
        met[i, M_JERK] = met[i, M_JERK] / dt
        for m in range(gapcheck.N_EVENTS):
            out.gc[r, i, m] = gs[i, gapcheck.RADAR_T + m]
    out.done[r] = done


Kernel = Callable[[Any, Any, KernelPlan, KernelOut], None]
"""A compiled kernel: ``kernel(law, fb_law, plan, out)``."""

# Kernels specialised for one law object (called directly, inlined), by law.
SPECIALISED: dict[Any, Any] = {linear_law: run_kernel_linear}


def compiled(law: Any, plan: KernelPlan, out: KernelOut, *, specialise: bool = True) -> Kernel:
    """The kernel for controller ``law``, compiled for laws of :data:`LAW_TYPE`.

    Compiling for the law's *type* (its signature) rather than for each law object keeps
    one machine-code kernel for every controller, cached on disk across processes; a law
    (any ``@njit`` function) is compiled for :data:`LAW_SIGNATURE` when first passed. A law
    with a kernel of its own in :data:`SPECIALISED` (the built-in linear law) gets that one
    unless ``specialise`` is false: the fallback law stays a first-class function there, so
    that kernel too is compiled once and cached on disk.
    """
    own = SPECIALISED.get(law) if specialise else None
    if own is None:
        sig = (LAW_TYPE, LAW_TYPE, typeof(plan), typeof(out))  # type: ignore[no-untyped-call]
        ensure_compiled(run_kernel, sig, "the kernel for any controller, about 20-60 s")
        return getattr(run_kernel.overloads[sig], "entry_point")  # type: ignore[no-any-return]  # noqa: B009
    sig1 = (LAW_TYPE, typeof(plan), typeof(out))  # type: ignore[no-untyped-call]
    ensure_compiled(own, sig1, "the kernel of the linear law, about 20-60 s")
    entry = getattr(own.overloads[sig1], "entry_point")  # noqa: B009

    def kernel(_law: Any, fb_law: Any, kp: KernelPlan, kout: KernelOut) -> None:
        entry(fb_law, kp, kout)

    return kernel
