"""The stages of a vehicle's step, as compiled functions every engine calls.

Each function is one stage of :mod:`platoonlab.step.pipeline` (or of the runtime's control
tick), written once: ``inline="always"`` makes Numba paste it into the compiled caller, so
the native kernel pays no call for it; called from Python (the runtime's control tick) it
is compiled on its own (:func:`platoonlab.step.pipeline.compiled_command`). Units: s, m,
m/s, m/s^2.
"""

from __future__ import annotations

import math
from typing import Any

from platoonlab.control.linear import linear_law
from platoonlab.jit import njit
from platoonlab.model.limits import limit_command
from platoonlab.modes import VehicleMode
from platoonlab.step.views import part

EPS = 1e-9
"""Tolerance of tick comparisons, in units of dt."""

# Mode codes (platoonlab.modes.VehicleMode) as plain ints, folded in as constants.
CACC = int(VehicleMode.CACC)
FALLBACK = int(VehicleMode.ACC)  # the [fallback] law
STOPPED = int(VehicleMode.STOPPED)
LEADER = int(VehicleMode.LEADER)


@njit(cache=True, inline="always")
def next_tick(tick_t: float, period: float) -> float:
    """The grid point after the tick at ``tick_t`` on the grid ``n period`` [s], computed
    from its index rather than by adding ``period`` (a sum of 8000 additions of 0.02 drifts
    by more than the ``EPS dt`` tolerance and would slip a tick by one step after ~160 s)."""
    return (math.floor(tick_t / period + 0.5) + 1.0) * period


@njit(cache=True, inline="always")
def due(t: float, next_t: float, period: float, dt: float) -> tuple[bool, float]:
    """Is a loop of ``period`` (0: every step) due at ``t``? Returns it and the next tick."""
    tick = period == 0.0 or t >= next_t - EPS * dt
    if tick and period > 0.0:
        next_t = next_tick(next_t, period)
    return tick, next_t


@njit(cache=True, inline="always")
def leader_command(
    t: float, dt: float, brake_t: float, brake_u: float, at_rest: bool, done: bool, u_t: float
) -> tuple[float, bool]:
    """u_0 at ``t``: the profile's ``u_t`` until ``brake_t``, then ``brake_u`` until the
    leader is ``at_rest`` and 0 for good after that (``done``). Returns u_0 and ``done``."""
    if t >= brake_t - EPS * dt:
        if at_rest:
            done = True
        return (0.0 if done else brake_u), done
    return u_t, done


@njit(cache=True, inline="always")
def delayed_into(
    out: Any,
    o: int,
    hist: Any,
    slot: int,
    q: int,
    j: int,
    coef: Any,
    r: int,
    c: int,
    k: int,
    t_sample: float,
    p0: float,
    v0: float,
) -> None:
    """State (p, v, a, u) of vehicle ``j`` at ``t_sample = t_k - Δ`` into ``out[o]``.

    ``Δ = q dt - s``: the sample of step ``k - q`` in the history ring ``hist`` (``slot``
    holds step ``k``) advanced by ``s`` with the exact lag coefficients ``coef[r, c]`` and the
    command held over that step. Before the start the vehicle is taken to have driven at
    its initial speed ``v0`` (at rest by default).
    """
    if k - q < 0:
        out[o, 0] = p0 + v0 * t_sample
        out[o, 1] = v0
        out[o, 2] = 0.0
        out[o, 3] = 0.0
        return
    hs = slot - q if slot >= q else slot - q + hist.shape[0]  # (k - q) % ring
    hp = hist[hs, j, 0]
    hv = hist[hs, j, 1]
    ha = hist[hs, j, 2]
    hu = hist[hs, j, 3]
    out[o, 0] = hp + coef[r, c, 4] * hv + coef[r, c, 5] * ha + coef[r, c, 6] * hu
    out[o, 1] = hv + coef[r, c, 2] * ha + coef[r, c, 3] * hu
    out[o, 2] = coef[r, c, 0] * ha + coef[r, c, 1] * hu
    out[o, 3] = hu


@njit(cache=True, inline="always")
def neighbour_view(
    t: float,
    first: int,
    last: int,
    link_src: Any,
    rx: Any,
    rx_ts: Any,
    timeout: float,
    predict: bool,
    horizon: float,
    vp: Any,
    vv: Any,
    va: Any,
    vu: Any,
    known: Any,
    on: Any,
) -> bool:
    """The neighbour entries of a law's view from the held data of links ``first:last``.

    ``rx[lk]`` is the newest (p, v, a, u) the receiver holds from sender ``link_src[lk]``,
    sampled at ``rx_ts[lk]`` [s]. ``known[j]`` is set for a neighbour whose data is at
    most ``timeout`` old; returns whether any is older (the view is stale). With
    ``predict`` the held state is extrapolated with its acceleration to ``t - horizon``,
    the time of the own entries the law gets (Δ when ``controller.delay_own_state``, else
    0), never backwards. A link with ``on[lk]`` false is ignored (a maneuver's phase has
    switched it off): its neighbour is not ``known`` and it never makes the view stale.
    """
    stale = False
    for lk in range(first, last):
        if not on[lk]:
            continue
        j = link_src[lk]
        age = t - rx_ts[lk]
        fresh = age <= timeout
        if not fresh:
            stale = True
        if predict:
            h = age - horizon
            h = max(h, 0.0)
            vp[j] = rx[lk, 0] + rx[lk, 1] * h + 0.5 * rx[lk, 2] * h * h
            vv[j] = rx[lk, 1] + rx[lk, 2] * h
        else:
            vp[j] = rx[lk, 0]
            vv[j] = rx[lk, 1]
        va[j] = rx[lk, 2]
        vu[j] = rx[lk, 3]
        known[j] = fresh
    return stale


@njit(cache=True, inline="always")
def command(
    law: Any,
    fb_law: Any,
    i: int,
    stale: bool,
    nbrs: Any,
    first: int,
    last: int,
    fb_nbr: Any,
    vp: Any,
    vv: Any,
    va: Any,
    vu: Any,
    known: Any,
    own_now: Any,
    gap: float,
    gap_rate: float,
    headway: Any,
    standstill: Any,
    length: Any,
    params: Any,
    pbuf: Any,
    mem: Any,
    mbuf: Any,
    fb_params: Any,
    fpbuf: Any,
    fmem: Any,
    fmbuf: Any,
    dt: float,
) -> float:
    """Follower ``i``'s command from its view: the ``[controller]`` law when no neighbour is
    stale, else the ``[fallback]`` law on the own sensors and the range sensor only. The
    fallback's own entries are the newest ``own_now`` (p, v, a), not the entries delayed by
    Δ for the law (``delay_own_state``): with no V2V data there is nothing to synchronise
    with, and the range sensor's gap is the newest too.

    ``law`` is ``None`` for the built-in linear law, called directly (this branch is pruned
    at compile time). ``params`` (N P,) holds every follower's parameter vector, ``mem``
    (N, M) and ``fmem`` their memories; the laws get scratch copies (``pbuf, mbuf, fpbuf,
    fmbuf``), since a view of a row at every call would cost two reference-count round
    trips. The view's ``known`` flags are cleared again for the next vehicle.
    """
    if stale:
        for lk in range(first, last):
            known[nbrs[lk]] = False
        known[i] = True
        vp[i] = own_now[0]
        vv[i] = own_now[1]
        va[i] = own_now[2]
        for m in range(fpbuf.shape[0]):
            fpbuf[m] = fb_params[i, m]
        for m in range(fmbuf.shape[0]):
            fmbuf[m] = fmem[i, m]
        cmd = fb_law(
            i, part(fb_nbr, i, i + 1), vp, vv, va, vu, known, gap, gap_rate,
            headway, standstill, length, fpbuf, fmbuf, dt,
        )  # fmt: skip
        for m in range(fmbuf.shape[0]):
            fmem[i, m] = fmbuf[m]
    elif law is None:
        n_par = pbuf.shape[0]
        cmd = linear_law(
            i, part(nbrs, first, last), vp, vv, va, vu, known, gap, gap_rate,
            headway, standstill, length, part(params, i * n_par, (i + 1) * n_par), mbuf, dt,
        )  # fmt: skip
    else:
        n_par = pbuf.shape[0]
        for m in range(n_par):
            pbuf[m] = params[i * n_par + m]
        for m in range(mbuf.shape[0]):
            mbuf[m] = mem[i, m]
        cmd = law(
            i, part(nbrs, first, last), vp, vv, va, vu, known, gap, gap_rate,
            headway, standstill, length, pbuf, mbuf, dt,
        )  # fmt: skip
        for m in range(mbuf.shape[0]):
            mem[i, m] = mbuf[m]
    for lk in range(first, last):
        known[nbrs[lk]] = False
    known[i] = False
    return float(cmd)


@njit(cache=True, inline="always")
def low_level(u_hl: Any, u_ll: Any, acc_lo: Any, acc_hi: Any, du_max: float) -> None:
    """One low-level tick of every vehicle: the held command through the jerk and
    acceleration limits (:func:`platoonlab.model.limits.limit_command`)."""
    for i in range(u_hl.shape[0]):
        u_ll[i] = limit_command(u_hl[i], u_ll[i], acc_lo[i], acc_hi[i], du_max)


@njit(cache=True, inline="always")
def mode_code(i: int, fallback: bool, stopped: bool) -> int:
    """The recorded mode of vehicle ``i``: LEADER, ACC (the fallback law), STOPPED (held at
    rest by the no-reverse rule) or CACC."""
    if i == 0:
        return LEADER
    if fallback:
        return FALLBACK
    if stopped:
        return STOPPED
    return CACC


@njit(cache=True)
def mode_codes(fallback: Any, stopped: Any, out: Any) -> None:
    """:func:`mode_code` of every vehicle into ``out`` (one call per step from Python)."""
    for i in range(out.shape[0]):
        out[i] = mode_code(i, fallback[i], stopped[i])
