"""Steps 1-4 of a platoon's time step, one run at a time, for every engine.

At step ``k`` (``t_k = k dt``), from the true state ``p, v, a`` (N,):

1. measure: speed and acceleration through the sensors, stored with the position in the
   history ring (what a vehicle uses for itself and broadcasts);
2. communicate: each link updates the state its receiver holds (continuous links: the
   sender's state exactly Δ ago unless this step's sample is lost; beacon links: send at
   the beacon period, deliver every packet that has arrived, keep the newest);
3. the leader's command u_0 (with brake-to-stop), then at each controller tick every
   follower's law on its view (:func:`~platoonlab.step.stages.neighbour_view`,
   :func:`~platoonlab.step.stages.command`): own state (delayed by Δ when
   ``delay_own_state``), the held neighbour states (extrapolated when ``stale =
   predict``) and its range sensor; if any neighbour's data is older than ``timeout`` the
   fallback law runs on the newest own sensors and the range sensor only; with
   ``[safety]`` on, the supervisor (:func:`~platoonlab.step.safety.supervise`) then filters
   the command on the range sensor and the predecessor's held broadcast; with
   ``[[faults]]`` the range sensor and the predecessor's position go through the injected
   faults (:mod:`~platoonlab.step.faults`) and with the gap check on
   (:mod:`~platoonlab.step.gapcheck`) the law and the supervisor get the trusted gap, or
   the vehicle makes a safe stop; with ``[[maneuvers]]`` (``kp.maneuvers``) each follower's
   law gets *effective* arrays built from its slot weights ``w[i]`` and extra gaps ``e[i]``
   (:mod:`platoonlab.maneuver`: ``h_eff = w h``, ``d_eff = w d + e``, ``L_eff = w L``), only
   its links with ``l_on`` are in its view, the supervisor hears the nearest slot ahead still
   in the platoon (``sup_src[i]``, :mod:`platoonlab.step.maneuvers`) and gets no predecessor
   acceleration when ``no_apred[i]`` (a foreign vehicle ahead) or its link is off, and a command
   override ``u_ovr[i]`` (NaN: none) replaces the command after the supervisor;
4. the low-level loop at its ticks: jerk and acceleration limits on the held command.

The output to the plants is left in ``StepState.u_ll``; step 5 (advance the plants) is the
engine's: the exact ZOH step in :mod:`platoonlab.sim.kernel`, SUMO in
:mod:`platoonlab.sumo.engine`. ``kp`` is a :class:`platoonlab.sim.kernel.KernelPlan`
(read by field name only, so this module does not import the simulator) and ``r`` its run.
The runtime's vehicle has its own I/O but the same view and law stages
(:func:`compiled_command`).
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import typeof, types

from platoonlab import sensors
from platoonlab.comms import kernel as ch
from platoonlab.comms.models import LOSS_STATE
from platoonlab.jit import njit
from platoonlab.step import faults, gapcheck, stages
from platoonlab.step.laws import LAW_TYPE
from platoonlab.step.safety import supervise

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
B = npt.NDArray[np.bool_]

NEXT_CTRL, NEXT_LL, LEADER_DONE = range(3)
"""Columns of :attr:`StepState.clock`."""


class StepState(NamedTuple):
    """What persists between steps of one run (N vehicles, Lk links, ring slots, cap
    packets in flight per link), and the run's constants the stages read at every step."""

    hist: F  # (ring, N, 4) measured p, v, a and the command u
    mv: F  # (N,) measured speed of this step [m/s]
    ma: F  # (N,) measured acceleration [m/s^2]
    u_hl: F  # (N,) held high-level command [m/s^2]
    u_ll: F  # (N,) held low-level output [m/s^2]
    fallback: B  # (N,) in the fallback law since the last controller tick
    episodes: F  # (N,) fallback episodes counted
    mem: F  # (N, mem_c) the law's memory
    fmem: F  # (N, mem_f) the fallback's memory
    rx: F  # (Lk, 4) held received state per link
    rx_ts: F  # (Lk,) its sample time [s]
    rx_seq: I64  # (Lk,) its packet number (beacon links)
    lstate: F  # (Lk, LOSS_STATE) the loss models' state
    next_send: F  # (Lk,) next beacon [s]
    sent: I64  # (Lk,) beacons sent
    fly: F  # (Lk, cap, 4) packets in flight
    fly_ts: F
    fly_arr: F
    fly_seq: I64
    fly_live: B
    clock: F  # (3,) next controller tick, next low-level tick [s], leader done (0/1)
    # constants of the run, unpacked once
    beacon: B  # (Lk,) beacon link (else continuous)
    lossy: B  # (Lk,) loses samples
    generic: B  # (Lk,) a loss model other than Bernoulli
    l_delay: F  # (Lk,) [s]
    l_loss: F  # (Lk,) Bernoulli p
    l_key: npt.NDArray[np.uint64]  # (Lk,) the run's and link's loss stream, keyed once
    headway: F  # (N,) [s]
    standstill: F  # (N,) [m]
    length: F  # (N,) [m]
    acc_lo: F  # (N,) [m/s^2]
    acc_hi: F  # (N,) [m/s^2]
    params: F  # (N P,) the laws' parameter vectors, flat
    fb_params: F  # (N, Pf)
    # scratch of the law calls
    pbuf: F
    mbuf: F
    fpbuf: F
    fmbuf: F
    vp: F
    vv: F
    va: F
    vu: F
    known: B
    own: F  # (1, 4) the own delayed state
    now: F  # (3,) the own newest p, v, a (the fallback's)
    sf: F  # (N, len(safety.COLUMNS)) the safety supervisor's parameters
    dnom: F  # (N,) u_nominal - u of the supervisor at the last controller tick [m/s^2]
    fl: F  # (F, 5) the run's injected faults (platoonlab.step.faults)
    gp: F  # (N, len(gapcheck.PARAMS)) the gap check's parameters
    gs: F  # (N, len(gapcheck.STATE)) its state
    # maneuvers (platoonlab.maneuver), set by the engine before each step; read only when
    # kp.maneuvers
    w: F  # (N, N) slot weights w[i, m] in [0, 1]
    e: F  # (N, N) extra spacing e[i, m] in front of slot m [m]
    l_on: B  # (Lk,) the receiver uses the link
    u_ovr: F  # (N,) command override [m/s^2], NaN for none
    no_apred: B  # (N,) do not trust the predecessor's broadcast acceleration
    sup_src: I64  # (N,) the slot whose broadcast the supervisor uses (-1: i - 1)
    hw_eff: F  # (N,) scratch: the effective headway, standstill and length of the law
    sd_eff: F
    ln_eff: F


@njit(cache=True)
def fresh_state(kp: Any, r: int) -> StepState:
    """The state before step 0 of run ``r``: every receiver knows its neighbours' initial
    p and v."""
    n = kp.p_init.shape[1]
    n_links = kp.link_src.shape[0]
    rows = kp.links[r]
    seed = kp.seeds[r]
    beacon = np.zeros(n_links, dtype=np.bool_)
    lossy = np.zeros(n_links, dtype=np.bool_)
    generic = np.zeros(n_links, dtype=np.bool_)
    l_delay = np.zeros(n_links)
    l_loss = np.zeros(n_links)
    l_key = np.zeros(n_links, dtype=np.uint64)
    rx = np.zeros((n_links, 4))
    for lk in range(n_links):
        beacon[lk] = rows[lk, ch.BEACON] != 0.0
        generic[lk] = rows[lk, ch.LMODEL] != 0.0
        lossy[lk] = generic[lk] or rows[lk, ch.LOSS] > 0.0
        l_delay[lk] = rows[lk, ch.DELAY]
        l_loss[lk] = rows[lk, ch.LOSS]
        l_key[lk] = ch.loss_key(seed, lk)
        j = kp.link_src[lk]
        rx[lk, 0] = kp.p_init[r, j]
        rx[lk, 1] = kp.v_init[r, j]
    n_par = kp.params.shape[2]
    cap = kp.cap
    return StepState(
        hist=np.zeros((kp.ring, n, 4)),
        mv=np.zeros(n),
        ma=np.zeros(n),
        u_hl=np.zeros(n),
        u_ll=np.zeros(n),
        fallback=np.zeros(n, dtype=np.bool_),
        episodes=np.zeros(n),
        mem=np.zeros((n, kp.mem_c)),
        fmem=np.zeros((n, kp.mem_f)),
        rx=rx,
        rx_ts=np.zeros(n_links),
        rx_seq=np.full(n_links, -1, dtype=np.int64),
        lstate=np.zeros((n_links, LOSS_STATE)),
        next_send=np.zeros(n_links),
        sent=np.zeros(n_links, dtype=np.int64),
        fly=np.zeros((n_links, cap, 4)),
        fly_ts=np.zeros((n_links, cap)),
        fly_arr=np.zeros((n_links, cap)),
        fly_seq=np.zeros((n_links, cap), dtype=np.int64),
        fly_live=np.zeros((n_links, cap), dtype=np.bool_),
        clock=np.zeros(3),
        beacon=beacon,
        lossy=lossy,
        generic=generic,
        l_delay=l_delay,
        l_loss=l_loss,
        l_key=l_key,
        headway=kp.headway[r].copy(),
        standstill=kp.standstill[r].copy(),
        length=kp.length[r].copy(),
        acc_lo=kp.acc_lo[r].copy(),
        acc_hi=kp.acc_hi[r].copy(),
        params=kp.params[r].copy().reshape(n * n_par),
        fb_params=kp.fb_params[r].copy(),
        pbuf=np.zeros(n_par),
        mbuf=np.zeros(kp.mem_c),
        fpbuf=np.zeros(kp.fb_params.shape[2]),
        fmbuf=np.zeros(kp.mem_f),
        vp=np.zeros(n),
        vv=np.zeros(n),
        va=np.zeros(n),
        vu=np.zeros(n),
        known=np.zeros(n, dtype=np.bool_),
        own=np.zeros((1, 4)),
        now=np.zeros(3),
        sf=kp.sf[r].copy(),
        dnom=np.zeros(n),
        fl=kp.faults[r].copy(),
        gp=kp.gp[r].copy(),
        gs=gapcheck.fresh_state(n),
        w=np.ones((n, n)),
        e=np.zeros((n, n)),
        l_on=np.ones(n_links, dtype=np.bool_),
        u_ovr=np.full(n, np.nan),
        no_apred=np.zeros(n, dtype=np.bool_),
        sup_src=np.full(n, -1, dtype=np.int64),
        hw_eff=kp.headway[r].copy(),
        sd_eff=kp.standstill[r].copy(),
        ln_eff=kp.length[r].copy(),
    )


@njit(cache=True, inline="always")
def measure(kp: Any, r: int, k: int, slot: int, p: Any, v: Any, a: Any, st: StepState) -> None:
    """Step 1: the speed and acceleration sensors, stored with the position in the history
    (``u``: the last output until this step's is known)."""
    seed = kp.seeds[r]
    speed_bias, speed_std = kp.sensors[r, sensors.SPEED], kp.sensors[r, sensors.SPEED + 1]
    accel_bias, accel_std = kp.sensors[r, sensors.ACCEL], kp.sensors[r, sensors.ACCEL + 1]
    hist = st.hist
    for i in range(p.shape[0]):
        st.mv[i] = sensors.noisy(v[i], speed_bias, speed_std, sensors.SPEED, seed, i, k)
        st.ma[i] = sensors.noisy(a[i], accel_bias, accel_std, sensors.ACCEL, seed, i, k)
        hist[slot, i, 0] = p[i]
        hist[slot, i, 1] = st.mv[i]
        hist[slot, i, 2] = st.ma[i]
        hist[slot, i, 3] = st.u_ll[i]


@njit(cache=True, inline="always")
def communicate(kp: Any, r: int, k: int, slot: int, p: Any, st: StepState) -> None:
    """Step 2: every link updates the state its receiver holds."""
    dt = kp.dt
    t = k * dt
    seed = kp.seeds[r]
    cap = kp.cap
    rx = st.rx
    for lk in range(kp.link_src.shape[0]):
        j = kp.link_src[lk]
        if not st.beacon[lk]:
            if st.lossy[lk]:
                if st.generic[lk]:
                    lost = ch.packet_lost(
                        kp.loss_draws, kp.links[r, lk], st.lstate, lk, seed, k,
                        p[j] - p[kp.link_dst[lk]],
                    )  # fmt: skip
                else:
                    lost = ch.bernoulli_loss_keyed(st.l_loss[lk], st.l_key[lk], k)
                if lost:
                    continue
            # the sender's state Δ ago: stored sample of step k - q advanced by s
            ts = t - st.l_delay[lk]
            stages.delayed_into(
                rx, lk, st.hist, slot, kp.l_q[r, lk], j, kp.l_coef, r, lk, k, ts,
                kp.p_init[r, j], kp.v_init[r, j],
            )  # fmt: skip
            st.rx_ts[lk] = ts
            continue
        if t >= st.next_send[lk] - stages.EPS * dt:
            seq = st.sent[lk]
            st.sent[lk] += 1
            st.next_send[lk] = stages.next_tick(st.next_send[lk], kp.links[r, lk, ch.PERIOD])
            row = kp.links[r, lk]
            if not ch.packet_lost(
                kp.loss_draws, row, st.lstate, lk, seed, seq, p[j] - p[kp.link_dst[lk]]
            ):
                s = seq % cap
                st.fly[lk, s, 0] = p[j]
                st.fly[lk, s, 1] = st.mv[j]
                st.fly[lk, s, 2] = st.ma[j]
                st.fly[lk, s, 3] = st.u_ll[j]
                st.fly_ts[lk, s] = t
                st.fly_arr[lk, s] = t + ch.packet_delay(kp.jitter_draws, row, lk, seed, seq)
                st.fly_seq[lk, s] = seq
                st.fly_live[lk, s] = True
        for s in range(cap):
            if st.fly_live[lk, s] and st.fly_arr[lk, s] <= t + stages.EPS * dt:
                st.fly_live[lk, s] = False
                if st.fly_seq[lk, s] > st.rx_seq[lk]:
                    st.rx_seq[lk] = st.fly_seq[lk, s]
                    for m in range(4):
                        rx[lk, m] = st.fly[lk, s, m]
                    st.rx_ts[lk] = st.fly_ts[lk, s]


@njit(cache=True, inline="always")
def control_step(
    law: Any,
    fb_law: Any,
    kp: Any,
    r: int,
    k: int,
    slot: int,
    p: Any,
    v: Any,
    a: Any,
    stopped: Any,
    gap: Any,
    gap_rate: Any,
    st: StepState,
) -> None:
    """Steps 1-4 at step ``k`` (history slot ``slot``) from the true state ``p, v, a``
    (N,), the plants' ``stopped`` flags and the range sensors' true ``gap, gap_rate``
    (N,) [m, m/s]; the output to the plants is left in ``st.u_ll`` [m/s^2]."""
    n = p.shape[0]
    dt = kp.dt
    t = k * dt
    seed = kp.seeds[r]
    measure(kp, r, k, slot, p, v, a, st)
    communicate(kp, r, k, slot, p, st)
    # 3. leader command, then the followers' laws at controller ticks
    u0, done = stages.leader_command(
        t, dt, kp.brake_t[r], kp.brake_u[r], stopped[0], st.clock[LEADER_DONE] > 0.0,
        kp.u0[kp.u0_row[r], k],
    )  # fmt: skip
    st.u_hl[0] = u0
    st.clock[LEADER_DONE] = 1.0 if done else 0.0
    ctrl_period = kp.ctrl_period[r]
    tick, next_ctrl = stages.due(t, st.clock[NEXT_CTRL], ctrl_period, dt)
    st.clock[NEXT_CTRL] = next_ctrl
    if tick:
        law_dt = ctrl_period if ctrl_period > 0.0 else dt
        gap_bias, gap_std = kp.sensors[r, sensors.GAP], kp.sensors[r, sensors.GAP + 1]
        horizon = kp.own_delay[r] if kp.delay_own else 0.0
        for i in range(1, n):
            if kp.delay_own:
                ts = t - kp.own_delay[r]
                stages.delayed_into(
                    st.own, 0, st.hist, slot, kp.own_q[r], i, kp.own_coef, r, i, k, ts,
                    kp.p_init[r, i], kp.v_init[r, i],
                )  # fmt: skip
                st.vp[i] = st.own[0, 0]
                st.vv[i] = st.own[0, 1]
                st.va[i] = st.own[0, 2]
            else:
                st.vp[i] = p[i]
                st.vv[i] = st.mv[i]
                st.va[i] = st.ma[i]
            st.vu[i] = st.u_hl[i]
            first = kp.rx_start[i]
            last = kp.rx_start[i + 1]
            stale = stages.neighbour_view(
                t, first, last, kp.link_src, st.rx, st.rx_ts, kp.timeout[r], kp.predict,
                horizon, st.vp, st.vv, st.va, st.vu, st.known, st.l_on,
            )  # fmt: skip
            st.known[i] = True
            if kp.maneuvers:  # the law's effective arrays in vehicle i's beliefs
                for m in range(n):
                    st.hw_eff[m] = st.w[i, m] * st.headway[m]
                    st.sd_eff[m] = st.w[i, m] * st.standstill[m] + st.e[i, m]
                    st.ln_eff[m] = st.w[i, m] * st.length[m]
                hw, sd, ln = st.hw_eff, st.sd_eff, st.ln_eff
            else:
                hw, sd, ln = st.headway, st.standstill, st.length
            gap_m = sensors.noisy(gap[i], gap_bias, gap_std, sensors.GAP, seed, i, k)
            plk = kp.pred_link[i]
            off = 0.0
            if kp.faulty:
                gap_m = faults.radar(st.fl, i, t, dt, gap_m, st.gs, gapcheck.HELD, seed, k)
                off = faults.v2v_offset(st.fl, i, t, dt)
                if plk >= 0:
                    st.vp[i - 1] += off
            if kp.gap_check:
                b_gap, b_age = gapcheck.v2v_gap(
                    st.rx, plk, t, st.rx_ts, off, p[i], st.length[i - 1]
                )
                gap_m = gapcheck.check(i, st.gp, st.gs, t, law_dt, gap_m, b_gap, b_age, gap_rate[i])
                if math.isnan(gap_m):
                    gap_m = 0.0  # a safe stop: the law's command is discarded below
                elif plk >= 0 and gapcheck.v2v_condemned(st.gs, i):
                    st.vp[i - 1] = st.vp[i] + st.length[i - 1] + gap_m
            st.now[0] = p[i]
            st.now[1] = st.mv[i]
            st.now[2] = st.ma[i]
            st.u_hl[i] = stages.command(
                law, fb_law, i, stale, kp.nbr_idx, first, last, kp.fb_nbr,
                st.vp, st.vv, st.va, st.vu, st.known, st.now, gap_m, gap_rate[i],
                hw, sd, ln, st.params, st.pbuf, st.mem, st.mbuf,
                st.fb_params, st.fpbuf, st.fmem, st.fmbuf, law_dt,
            )  # fmt: skip
            if kp.safety:
                lk = kp.pred_link[i]
                if kp.maneuvers and st.sup_src[i] >= 0:
                    lk = -1  # the link from the nearest slot ahead still in the platoon
                    for m in range(first, last):
                        if kp.link_src[m] == st.sup_src[i]:
                            lk = m
                a_pred = st.rx[lk, 2] if lk >= 0 else np.nan
                age = t - st.rx_ts[lk] if lk >= 0 else np.inf
                if kp.maneuvers and (st.no_apred[i] or (lk >= 0 and not st.l_on[lk])):
                    a_pred = np.nan  # a foreign vehicle ahead, or a link the phase ignores
                    if lk >= 0 and not st.l_on[lk]:
                        age = np.inf
                u_nom = st.u_hl[i]
                st.u_hl[i] = supervise(
                    u_nom, i, st.sf, gap_m, gap_rate[i], st.mv[i], st.ma[i], a_pred, age
                )
                st.dnom[i] = u_nom - st.u_hl[i]
            if kp.gap_check and not math.isnan(st.gs[i, gapcheck.STOP_T]):
                st.u_hl[i] = -st.gp[i, gapcheck.DECEL]  # the gap check's safe stop
            if kp.maneuvers and not math.isnan(st.u_ovr[i]):
                st.u_hl[i] = st.u_ovr[i]  # a maneuver's command (a leaver in lane 1)
                st.dnom[i] = 0.0  # the supervisor's output is not used: no intervention
            if stale and not st.fallback[i]:
                st.episodes[i] += 1.0
            st.fallback[i] = stale
    # 4. low-level loop
    tick, next_ll = stages.due(t, st.clock[NEXT_LL], kp.ll_period[r], dt)
    st.clock[NEXT_LL] = next_ll
    if tick:
        stages.low_level(st.u_hl, st.u_ll, st.acc_lo, st.acc_hi, kp.du_max[r])


def compiled_step(plan: Any, st: StepState) -> Any:
    """:func:`control_step` compiled for laws of the law *type*
    (:data:`platoonlab.step.laws.LAW_TYPE`) rather than for each law object, as the native
    engine does: one machine-code step for every controller, cached on disk across
    processes (compiling per law object would recompile in every process)."""
    vec = typeof(np.zeros(1))  # type: ignore[no-untyped-call]
    flags = typeof(np.zeros(1, dtype=np.bool_))  # type: ignore[no-untyped-call]
    sig = (
        LAW_TYPE, LAW_TYPE, typeof(plan), types.int64, types.int64, types.int64,  # type: ignore[no-untyped-call]
        vec, vec, vec, flags, vec, vec, typeof(st),  # type: ignore[no-untyped-call]
    )  # fmt: skip
    if sig not in control_step.overloads:
        control_step.compile(sig)
    return getattr(control_step.overloads[sig], "entry_point")  # noqa: B009


# ---------------------------------------------------------------------------- the runtime
# A vehicle process runs one follower's control tick from Python at the controller rate,
# on its own I/O (fused estimates, delivered beacons), through the same view and law stages
# (platoonlab.runtime.supervisor): stages.neighbour_view is called as it is (compiled for
# its argument types on first use), stages.command through compiled_command.


def compiled_command() -> Any:
    """:func:`~platoonlab.step.stages.command` compiled for laws of the law *type* (one
    machine code for every controller, cached on disk), to be called from Python with
    :class:`~platoonlab.step.laws.LawAddress` laws."""
    vec = types.float64[::1]
    mat = types.float64[:, ::1]
    ints = types.int64[::1]
    flags = types.boolean[::1]
    f, i64, b = types.float64, types.int64, types.boolean
    sig = (
        LAW_TYPE, LAW_TYPE, i64, b, ints, i64, i64, ints, vec, vec, vec, vec, flags, vec, f, f,
        vec, vec, vec, vec, vec, mat, vec, mat, vec, mat, vec, f,
    )  # fmt: skip
    if sig not in stages.command.overloads:
        stages.command.compile(sig)
    return getattr(stages.command.overloads[sig], "entry_point")  # noqa: B009
