"""The compiled time loop: many runs of one platoon structure, stepped run by run.

Per step ``k`` (``t_k = k dt``), for each run: steps 1-4 of the shared pipeline
(:mod:`platoonlab.step.pipeline`: measure and store, communicate, the leader's command and
the followers' laws at controller ticks, the low-level loop), then

5. record the state at ``t_k`` and the command held over ``[t_k, t_{k+1})``, accumulate the
   metrics, detect collisions (gap <= 0), then advance every vehicle by the exact ZOH step.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import numpy.typing as npt
from numba import njit, typeof

from platoonlab.control.linear import linear_law
from platoonlab.model.limits import advance_c
from platoonlab.sim.jitcache import ensure_compiled
from platoonlab.step import stages
from platoonlab.step.laws import LAW_TYPE
from platoonlab.step.pipeline import control_step, fresh_state
from platoonlab.step.stages import mode_code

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
)
M_EMAX, M_ESQ, M_GAP, M_JERK, M_FBT, M_FBN, M_AMAX = range(len(METRICS))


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
def run_kernel_linear(fb_law: Any, kp: KernelPlan, out: KernelOut) -> None:
    """:func:`run_kernel` for the built-in linear law, called directly rather than through a
    first-class function (which Numba cannot inline): the same law and the same arithmetic,
    so the same results to the last bit, without the indirect call per vehicle and step."""
    for r in range(kp.seeds.shape[0]):
        _run_one(None, fb_law, kp, out, r)


@njit(cache=True)
def _run_one(law: Any, fb_law: Any, kp: KernelPlan, out: KernelOut, r: int) -> None:
    # Steps 1-4 are the shared pipeline (platoonlab.step.pipeline, inlined here); this
    # loop adds step 5: record, metrics, collisions and the exact ZOH step of the plants.
    n = kp.p_init.shape[1]
    dt = kp.dt
    headway = kp.headway[r]
    standstill = kp.standstill[r]
    length = kp.length[r]
    coef = kp.coef[r]
    vmax = kp.vmax[r]
    allow_rev = kp.allow_rev[r]
    ring = kp.ring
    keep = out.keep
    st = fresh_state(kp, r)

    p = kp.p_init[r].copy()
    v = kp.v_init[r].copy()
    a = np.zeros(n)
    stopped = np.zeros(n, dtype=np.bool_)
    for i in range(n):
        stopped[i] = v[i] <= 0.0 and not allow_rev[i]
    gap = np.full(n, np.nan)  # true range to the predecessor [m]
    gap_rate = np.zeros(n)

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
    done = kp.n_steps + 1

    slot = ring - 1
    for k in range(kp.n_steps + 1):
        t = k * dt
        # slot of step k in the history ring (k % ring, without a division per read)
        slot = slot + 1 if slot + 1 < ring else 0
        for i in range(1, n):
            gap[i] = p[i - 1] - p[i] - length[i - 1]
            gap_rate[i] = v[i - 1] - v[i]
        control_step(law, fb_law, kp, r, k, slot, p, v, a, stopped, gap, gap_rate, st)

        # 5. record, metrics, collisions, advance
        collided = False
        for i in range(n):
            mode = mode_code(i, st.fallback[i], stopped[i])
            if mode == FALLBACK:
                met[i, M_FBT] += dt
            if keep:
                out.p[r, k, i] = p[i]
                out.v[r, k, i] = v[i]
                out.a[r, k, i] = a[i]
                out.u[r, k, i] = st.u_ll[i]
                out.mode[r, k, i] = mode
            met[i, M_AMAX] = max(met[i, M_AMAX], abs(a[i]))
            if i > 0:
                e = gap[i] - (headway[i] * v[i] + standstill[i])
                met[i, M_EMAX] = max(met[i, M_EMAX], abs(e))
                met[i, M_ESQ] += e * e
                met[i, M_GAP] = min(met[i, M_GAP], gap[i])
                if gap[i] <= 0.0:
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
                st.u_ll[i],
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
            st.hist[slot, i, 3] = u_app
            # max |a_{k+1} - a_k| here, divided by dt once at the end: x -> x / dt is
            # monotonic in floating point, so the result is the max of the quotients exactly
            met[i, M_JERK] = max(met[i, M_JERK], abs(a[i] - a_old))
    for i in range(n):
        met[i, M_JERK] = met[i, M_JERK] / dt
        met[i, M_FBN] = st.episodes[i]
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
