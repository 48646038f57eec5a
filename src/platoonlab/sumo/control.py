"""Our side of the co-simulation: sensing, channels and controllers for one step.

SUMO moves the vehicles; at every step ``k`` this computes the commands from the state SUMO
reports, with the very pieces the native engine uses (:mod:`platoonlab.sim.plan` arrays,
:mod:`platoonlab.comms.kernel` channels, :mod:`platoonlab.sensors`, the controllers' Numba
laws, :func:`platoonlab.model.limits.limit_command`), in the order of steps 1-4 of
:mod:`platoonlab.sim.kernel`: measure and store, communicate, leader command and laws,
low-level loop. Step 5 (advance) is SUMO's. The native kernel keeps these steps inside its
compiled time loop, so they are restated here for one run and one step; keep both in line.

Differences from the native engine, all due to the plant living in SUMO: the range sensor
is SUMO's (the nearest vehicle ahead on the lane, which may be an intruder, see
:mod:`platoonlab.sumo.traffic`), and ``u`` stored for the channels is the command sent, not
the one SUMO's engine model finally applied.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit, typeof, types

from platoonlab import sensors
from platoonlab.comms import kernel as ch
from platoonlab.model.limits import limit_command
from platoonlab.sim.kernel import LAW_SIGNATURE, LAW_TYPE, KernelPlan

F = npt.NDArray[np.float64]

_EPS = 1e-9  # tolerance of tick comparisons, in units of dt
NEXT_CTRL, NEXT_LL, LEADER_DONE = range(3)


class ControlState(NamedTuple):
    """What persists between steps for one run (shapes as in the native kernel)."""

    hist: F  # (ring, N, 4) measured p, v, a and the command u
    u_hl: F  # (N,) held high-level command [m/s^2]
    u_ll: F  # (N,) held low-level output [m/s^2]
    fallback: npt.NDArray[np.bool_]  # (N,)
    mem: F  # (N, mem_c)
    fmem: F  # (N, mem_f)
    rx: F  # (Lk, 4) held received state per link
    rx_ts: F  # (Lk,) its sample time [s]
    rx_seq: npt.NDArray[np.int64]
    bad: npt.NDArray[np.bool_]
    next_send: F
    sent: npt.NDArray[np.int64]
    fly: F  # (Lk, cap, 4)
    fly_ts: F
    fly_arr: F
    fly_seq: npt.NDArray[np.int64]
    fly_live: npt.NDArray[np.bool_]
    clock: F  # next controller tick, next low-level tick [s], leader done (0/1)
    episodes: F  # (N,) fallback episodes counted


def new_state(kp: KernelPlan, r: int = 0) -> ControlState:
    """The state before step 0: every receiver knows its neighbours' initial p and v."""
    n = kp.p_init.shape[1]
    links = kp.link_src.shape[0]
    rx = np.zeros((links, 4))
    rx[:, 0] = kp.p_init[r, kp.link_src]
    rx[:, 1] = kp.v_init[r, kp.link_src]
    return ControlState(
        hist=np.zeros((kp.ring, n, 4)),
        u_hl=np.zeros(n),
        u_ll=np.zeros(n),
        fallback=np.zeros(n, dtype=np.bool_),
        mem=np.zeros((n, kp.mem_c)),
        fmem=np.zeros((n, kp.mem_f)),
        rx=rx,
        rx_ts=np.zeros(links),
        rx_seq=np.full(links, -1, dtype=np.int64),
        bad=np.zeros(links, dtype=np.bool_),
        next_send=np.zeros(links),
        sent=np.zeros(links, dtype=np.int64),
        fly=np.zeros((links, kp.cap, 4)),
        fly_ts=np.zeros((links, kp.cap)),
        fly_arr=np.zeros((links, kp.cap)),
        fly_seq=np.zeros((links, kp.cap), dtype=np.int64),
        fly_live=np.zeros((links, kp.cap), dtype=np.bool_),
        clock=np.zeros(3),
        episodes=np.zeros(n),
    )


@njit(cache=True)
def control_step(
    law: Any,
    fb_law: Any,
    kp: KernelPlan,
    r: int,
    k: int,
    p: Any,
    v: Any,
    a: Any,
    stopped: Any,
    gap: Any,
    gap_rate: Any,
    st: ControlState,
) -> None:
    """Commands for step ``k`` from the true state ``p, v, a`` (N,) SUMO reports, the
    vehicles' ``stopped`` flags and range sensors ``gap, gap_rate`` (N,) [m, m/s]; the
    output to the plants is left in ``st.u_ll`` [m/s^2]."""
    n = p.shape[0]
    n_links = kp.link_src.shape[0]
    dt = kp.dt
    t = k * dt
    seed = kp.seeds[r]
    sens = kp.sensors[r]
    rows = kp.links[r]
    slot = k % kp.ring
    hist = st.hist
    mv = np.zeros(n)
    ma = np.zeros(n)
    # 1. measure and store (u: the command of the previous step until this one's is known)
    for i in range(n):
        mv[i] = sensors.measure(v[i], sens, sensors.SPEED, seed, i, k)
        ma[i] = sensors.measure(a[i], sens, sensors.ACCEL, seed, i, k)
        hist[slot, i, 0] = p[i]
        hist[slot, i, 1] = mv[i]
        hist[slot, i, 2] = ma[i]
        hist[slot, i, 3] = st.u_ll[i]
    tmp = np.zeros(4)
    tmp2 = np.zeros(4)
    # 2. communicate
    for lk in range(n_links):
        j = kp.link_src[lk]
        row = rows[lk]
        if row[ch.BEACON] == 0.0:
            if not ch.draw_loss(row, st.bad, lk, seed, k):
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
                st.rx[lk, :] = tmp
                st.rx_ts[lk] = t - row[ch.DELAY]
            continue
        if t >= st.next_send[lk] - _EPS * dt:
            seq = st.sent[lk]
            st.sent[lk] += 1
            st.next_send[lk] += row[ch.PERIOD]
            if not ch.draw_loss(row, st.bad, lk, seed, seq):
                s = seq % kp.cap
                st.fly[lk, s, 0] = p[j]
                st.fly[lk, s, 1] = mv[j]
                st.fly[lk, s, 2] = ma[j]
                st.fly[lk, s, 3] = st.u_ll[j]
                st.fly_ts[lk, s] = t
                st.fly_arr[lk, s] = t + ch.draw_delay(row, lk, seed, seq)
                st.fly_seq[lk, s] = seq
                st.fly_live[lk, s] = True
        for s in range(kp.cap):
            if st.fly_live[lk, s] and st.fly_arr[lk, s] <= t + _EPS * dt:
                st.fly_live[lk, s] = False
                if st.fly_seq[lk, s] > st.rx_seq[lk]:
                    st.rx_seq[lk] = st.fly_seq[lk, s]
                    st.rx[lk, :] = st.fly[lk, s, :]
                    st.rx_ts[lk] = st.fly_ts[lk, s]
    # 3. leader command, then the followers' laws at controller ticks
    if t >= kp.brake_t[r] - _EPS * dt:
        if stopped[0]:
            st.clock[LEADER_DONE] = 1.0
        st.u_hl[0] = 0.0 if st.clock[LEADER_DONE] > 0.0 else kp.brake_u[r]
    else:
        st.u_hl[0] = kp.u0[kp.u0_row[r], k]
    ctrl_period = kp.ctrl_period[r]
    ll_period = kp.ll_period[r]
    law_dt = ctrl_period if ctrl_period > 0.0 else dt
    tick = ctrl_period == 0.0 or t >= st.clock[NEXT_CTRL] - _EPS * dt
    if tick and ctrl_period > 0.0:
        st.clock[NEXT_CTRL] += ctrl_period
    vp = np.zeros(n)
    vv = np.zeros(n)
    va = np.zeros(n)
    vu = np.zeros(n)
    known = np.zeros(n, dtype=np.bool_)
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
                t - kp.own_delay[r],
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
        vu[i] = st.u_hl[i]
        stale = False
        for lk in range(kp.rx_start[i], kp.rx_start[i + 1]):
            j = kp.link_src[lk]
            age = t - st.rx_ts[lk]
            if age > kp.timeout[r]:
                stale = True
            if kp.predict:
                ch.predict(st.rx[lk], age, tmp2)
            else:
                tmp2[:] = st.rx[lk]
            vp[j] = tmp2[0]
            vv[j] = tmp2[1]
            va[j] = tmp2[2]
            vu[j] = tmp2[3]
            known[j] = True
        known[i] = True
        gap_m = sensors.measure(gap[i], sens, sensors.GAP, seed, i, k)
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
                gap_rate[i],
                kp.headway[r],
                kp.standstill[r],
                kp.length[r],
                kp.fb_params[r, i],
                st.fmem[i],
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
                gap_rate[i],
                kp.headway[r],
                kp.standstill[r],
                kp.length[r],
                kp.params[r, i],
                st.mem[i],
                law_dt,
            )
        for lk in range(kp.rx_start[i], kp.rx_start[i + 1]):
            known[kp.link_src[lk]] = False
        known[i] = False
        st.u_hl[i] = cmd
        if stale and not st.fallback[i]:
            st.episodes[i] += 1.0
        st.fallback[i] = stale
    # 4. low-level loop
    if ll_period == 0.0 or t >= st.clock[NEXT_LL] - _EPS * dt:
        if ll_period > 0.0:
            st.clock[NEXT_LL] += ll_period
        for i in range(n):
            st.u_ll[i] = limit_command(
                st.u_hl[i], st.u_ll[i], kp.acc_lo[r, i], kp.acc_hi[r, i], kp.du_max[r]
            )


def compiled_step(plan: KernelPlan, st: ControlState) -> Any:
    """:func:`control_step` compiled for laws of the law *type*
    (:data:`platoonlab.sim.kernel.LAW_TYPE`) rather than for each law object, as the
    native engine does: one machine-code step for every controller, cached on disk across
    processes (compiling per law object would recompile in every process)."""
    vec = typeof(np.zeros(1))  # type: ignore[no-untyped-call]
    flags = typeof(np.zeros(1, dtype=np.bool_))  # type: ignore[no-untyped-call]
    sig = (
        LAW_TYPE, LAW_TYPE, typeof(plan), types.int64, types.int64,  # type: ignore[no-untyped-call]
        vec, vec, vec, flags, vec, vec, typeof(st),  # type: ignore[no-untyped-call]
    )  # fmt: skip
    if sig not in control_step.overloads:
        control_step.compile(sig)
    return getattr(control_step.overloads[sig], "entry_point")  # noqa: B009


class LawAddress:
    """A controller law as a first-class function whose machine-code address is resolved
    once (Numba's wrapper address protocol). Handing the law's dispatcher to the compiled
    step instead makes Numba look its compiled version up at every call, which costs more
    than the step itself when called once per SUMO step from Python."""

    def __init__(self, law: Any) -> None:
        cres = law.get_compile_result(LAW_SIGNATURE)  # compiles (or loads) it if needed
        self.law = law  # keeps the machine code alive
        self._address = int(
            cres.library.get_pointer_to_function(cres.fndesc.llvm_cfunc_wrapper_name)
        )

    def __wrapper_address__(self) -> int:
        return self._address
