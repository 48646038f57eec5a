"""From configs to the arrays of the compiled engine (:class:`~platoonlab.sim.kernel.KernelPlan`).

Runs in one batch share the platoon's structure (vehicles, topology, controller and
fallback kinds, dt, duration, staleness rule, ``delay_own_state``, ``stop_on_collision``)
and may differ in everything numeric: gains, headways, τ, delays, jitter, loss, rates,
limits, noise, leader profile, initial state and seed.

The leader profile of a run is its config's ``[[leader.segments]]`` evaluated on its grid
(:func:`platoonlab.scenario.leader_profile`) unless the run is given a leader object
(:mod:`platoonlab.sim.leader`), which then replaces the segments.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab import bounds, sensors, topology
from platoonlab.comms import channel, models
from platoonlab.comms.rng import run_seed
from platoonlab.config import Config
from platoonlab.control.base import pack_vehicles
from platoonlab.errors import SimulationError
from platoonlab.maneuver.plan import build_plan
from platoonlab.model.lag import coefficient_vector
from platoonlab.scenario import LeaderProfile, initial_state, leader_profile
from platoonlab.sim.kernel import KernelPlan
from platoonlab.sim.leader import LeaderInput, checked
from platoonlab.step import faults, gapcheck, safety

F = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Structure:
    """What every run of a batch must share."""

    n: int
    links: tuple[tuple[int, int], ...]  # (sender, receiver), sorted by receiver
    law: Any
    fb_law: Any
    n_steps: int
    dt: float
    stop_on_collision: bool
    delay_own: bool
    predict: bool
    mem_c: int
    mem_f: int
    safety: bool = False  # the safety supervisor (platoonlab.step.safety) is on
    gap_check: bool = False  # the redundant gap check (platoonlab.step.gapcheck) is on
    maneuvers: bool = False  # [[maneuvers]]: links of the union topology, the stepped engine


def topology_of(config: Config) -> topology.Topology:
    """The topology the link tables are built on: the config's, or with ``[[maneuvers]]``
    the union of every phase's (:mod:`platoonlab.maneuver.plan`)."""
    if config.maneuvers:
        return build_plan(config).union
    return config.topology


def structure(config: Config) -> Structure:
    """The shared part of ``config`` (see the module docstring)."""
    topo = topology_of(config)
    links = tuple((j, i) for i in range(topo.vehicles) for j in topo.neighbors[i])
    for cls, field in ((config.controller_cls, "controller"), (config.fallback_cls, "fallback")):
        if not hasattr(cls, "law") or not hasattr(cls, "pack"):
            raise SimulationError(
                f"{field}.kind: controller {cls.kind!r} has no compiled 'law' and 'pack'"
            )
    return Structure(
        n=config.n,
        links=links,
        law=config.controller_cls.law,
        fb_law=config.fallback_cls.law,
        n_steps=round(config.sim.duration / config.sim.dt),
        dt=config.sim.dt,
        stop_on_collision=config.sim.stop_on_collision,
        delay_own=config.controller.delay_own_state,
        predict=config.comms.stale == "predict",
        mem_c=max(1, int(getattr(config.controller_cls, "memory", 0))),
        mem_f=max(1, int(getattr(config.fallback_cls, "memory", 0))),
        safety=config.safety.active(runtime=False),
        gap_check=config.gap_check.active(faults=bool(config.faults)),
        maneuvers=bool(config.maneuvers),
    )


def _split_delay(delay: F, dt: float) -> tuple[npt.NDArray[np.int64], F]:
    """Δ = q dt - s with q = ceil(Δ / dt) and 0 <= s < dt (s = 0 on the grid)."""
    q = np.ceil(delay / dt - 1e-9).astype(np.int64)
    s = np.clip(q * dt - delay, 0.0, None)
    return q, s


def build(
    configs: Sequence[Config],
    seeds: Sequence[int] | None = None,
    leaders: Sequence[LeaderInput | None] | None = None,
) -> tuple[Structure, KernelPlan, tuple[LeaderProfile, ...]]:
    """Kernel arrays for the runs ``configs`` (engine seeds: ``run_seed(comms.seed)`` unless
    ``seeds`` are given; leader profiles: each config's segments, except for the runs given
    a leader object in ``leaders``, one entry or None per run)."""
    if not configs:
        raise SimulationError("a batch needs at least one run")
    if leaders is not None and len(leaders) != len(configs):
        raise SimulationError(f"leaders: {len(leaders)} given for {len(configs)} runs")
    st = structure(configs[0])
    for k, cfg in enumerate(configs[1:], start=1):
        other = structure(cfg)
        if other != st:
            raise SimulationError(
                f"run {k}: differs from run 0 in its structure (vehicles, topology,"
                " controller kinds, dt, duration, comms.stale, delay_own_state, safety,"
                " gap_check)"
            )
    r_count, n, n_links = len(configs), st.n, len(st.links)
    dt = st.dt
    src = np.array([j for j, _ in st.links], dtype=np.int64)
    dst = np.array([i for _, i in st.links], dtype=np.int64)
    rx_start = np.searchsorted(dst, np.arange(n + 1)).astype(np.int64)

    tau = np.array([[v.tau for v in c.vehicles] for c in configs])
    coef = coefficient_vector(tau, dt)
    own_delay = np.array([c.comms.delay for c in configs])
    own_q, own_s = _split_delay(own_delay, dt)
    own_coef = coefficient_vector(tau, own_s[:, None])
    rows = np.stack([channel.link_table(c.comms, st.links, dt) for c in configs]).reshape(
        r_count, n_links, len(channel.COLUMNS)
    )
    l_delay = rows[:, :, channel.COL["delay"]]
    l_q, l_s = _split_delay(l_delay, dt)
    l_q = np.where(rows[:, :, channel.COL["beacon"]] > 0, 0, l_q)
    l_coef = coefficient_vector(tau[:, src] if n_links else np.ones((r_count, 0)), l_s)

    params = _stack([pack_vehicles(c.controller_cls, None, c) for c in configs])
    fb_params = _stack([pack_vehicles(c.fallback_cls, c.fallback_gains, c) for c in configs])

    def per_vehicle(name: str) -> F:
        return np.array([[float(getattr(v, name)) for v in c.vehicles] for c in configs])

    lo = np.array(
        [[(v.accel_limits or (-math.inf, math.inf))[0] for v in c.vehicles] for c in configs]
    )
    hi = np.array(
        [[(v.accel_limits or (-math.inf, math.inf))[1] for v in c.vehicles] for c in configs]
    )
    vmax = np.array([[v.max_speed or math.inf for v in c.vehicles] for c in configs])
    allow = np.array([[v.allow_reverse for v in c.vehicles] for c in configs], dtype=np.bool_)

    ctrl_period = np.array([1.0 / c.controller.rate if c.controller.rate else 0.0 for c in configs])
    ll_period = np.array([1.0 / c.lowlevel.rate if c.controller.rate else 0.0 for c in configs])
    du_max = np.array(
        [
            c.lowlevel.jerk_limit * (llp if llp > 0 else dt) if c.lowlevel.jerk_limit else math.inf
            for c, llp in zip(configs, ll_period, strict=True)
        ]
    )

    if st.safety:
        sf = np.stack(
            [
                safety.vehicle_rows(c, cp, lp, du, dt)
                for c, cp, lp, du in zip(configs, ctrl_period, ll_period, du_max, strict=True)
            ]
        )
    else:
        sf = np.zeros((r_count, n, len(safety.COLUMNS)))

    width = max(len(c.faults) for c in configs)
    fault_rows = np.stack([faults.pack(c, width) for c in configs])
    if st.gap_check:
        gp = np.stack([gapcheck.vehicle_rows(c) for c in configs])
    else:
        gp = np.zeros((r_count, n, len(gapcheck.PARAMS)))

    profiles = _profiles(configs, leaders)
    u0_rows: list[F] = []
    u0_row = np.zeros(r_count, dtype=np.int64)
    row_of: dict[int, int] = {}  # id of a profile -> its row (runs share profile objects)
    for k, prof in enumerate(profiles):
        if id(prof) in row_of:
            u0_row[k] = row_of[id(prof)]
            continue
        for m, existing in enumerate(u0_rows):
            if np.array_equal(existing, prof.u):
                u0_row[k] = m
                break
        else:
            u0_row[k] = len(u0_rows)
            u0_rows.append(prof.u)
        row_of[id(prof)] = int(u0_row[k])

    inits = [_initial(c) for c in configs]
    engine_seeds = np.array(
        [run_seed(c.comms.seed) for c in configs]
        if seeds is None
        else [run_seed(s) for s in seeds],
        dtype=np.uint64,
    )
    ring = int(max(own_q.max(), l_q.max() if n_links else 0)) + 2
    plan = KernelPlan(
        link_src=src,
        rx_start=rx_start,
        link_dst=dst,
        nbr_idx=src.copy(),
        fb_nbr=np.maximum(np.arange(n, dtype=np.int64) - 1, 0),
        coef=coef,
        own_delay=own_delay,
        own_q=own_q,
        own_coef=own_coef,
        links=rows,
        loss_draws=models.loss_draws(),
        jitter_draws=models.jitter_draws(),
        l_q=l_q.astype(np.int64),
        l_coef=l_coef.reshape(r_count, n_links, 7),
        params=params,
        fb_params=fb_params,
        headway=per_vehicle("headway"),
        standstill=per_vehicle("standstill"),
        length=per_vehicle("length"),
        acc_lo=lo,
        acc_hi=hi,
        vmax=vmax,
        allow_rev=allow,
        du_max=du_max,
        sensors=np.stack([sensors.pack(c.sensors) for c in configs]),
        timeout=np.array([c.comms.timeout or math.inf for c in configs]),
        u0=np.stack(u0_rows),
        u0_row=u0_row,
        brake_t=np.array([p.brake_start for p in profiles]),
        brake_u=np.array([p.brake_value for p in profiles]),
        p_init=np.stack([p for p, _ in inits]),
        v_init=np.stack([v for _, v in inits]),
        seeds=engine_seeds,
        ctrl_period=ctrl_period,
        ll_period=ll_period,
        dt=float(dt),
        n_steps=int(st.n_steps),
        stop_on_collision=bool(st.stop_on_collision),
        delay_own=bool(st.delay_own),
        predict=bool(st.predict),
        mem_c=int(st.mem_c),
        mem_f=int(st.mem_f),
        ring=ring,
        cap=channel.flight_capacity(rows.reshape(-1, len(channel.COLUMNS))),
        safety=bool(st.safety),
        sf=sf,
        pred_link=_predecessor_links(st),
        faulty=width > 0,
        faults=fault_rows,
        gap_check=bool(st.gap_check),
        gp=gp,
        maneuvers=bool(st.maneuvers),
    )
    return st, plan, profiles


def _initial(config: Config) -> tuple[F, F]:
    """The initial positions and speeds: the maneuver plan's with ``[[maneuvers]]`` (the
    platoon closed over the joiners' slots), else :func:`platoonlab.scenario.initial_state`."""
    if config.maneuvers:
        mp = build_plan(config)
        return np.array(mp.p_init), np.array(mp.v_init)
    return initial_state(config)


def _predecessor_links(st: Structure) -> npt.NDArray[np.int64]:
    """Per vehicle, the index of the link from its predecessor in ``st.links``, -1 when it
    does not hear it (:func:`platoonlab.step.safety.predecessor_links` on these links)."""
    out = np.full(st.n, -1, dtype=np.int64)
    for lk, (j, i) in enumerate(st.links):
        if j == i - 1:
            out[i] = lk
    return out


def _profiles(
    configs: Sequence[Config], leaders: Sequence[LeaderInput | None] | None = None
) -> tuple[LeaderProfile, ...]:
    """The leader profile of each run: its leader object, validated against its config
    (:func:`platoonlab.sim.leader.checked`; checked once per object), else its segments,
    evaluated once per distinct ``[leader]``, duration, dt and config folder (a batch of
    10,000 runs would otherwise hold 10,000 copies)."""
    done: dict[tuple[Any, ...], LeaderProfile] = {}
    out = []
    given_all = leaders if leaders is not None else [None] * len(configs)
    for k, (c, given) in enumerate(zip(configs, given_all, strict=True)):
        if given is not None:
            key: tuple[Any, ...] = ("object", id(given), c.sim.duration, c.sim.dt)
            if key not in done:
                where = "leader" if len(configs) == 1 else f"leaders[{k}]"
                done[key] = checked(given, c, where)
            out.append(done[key])
            continue
        key = (c.leader, c.sim.duration, c.sim.dt, c.base_dir)
        if key not in done:
            done[key] = leader_profile(c)
        out.append(done[key])
    return tuple(out)


def _stack(mats: Sequence[F]) -> F:
    width = max(m.shape[1] for m in mats)
    out = np.zeros((len(mats), mats[0].shape[0], width))
    for k, m in enumerate(mats):
        out[k, :, : m.shape[1]] = m
    return out


# --------------------------------------------------------------------------- memory
BYTES_KEPT = 4 * 8 + 1
"""Bytes the engine keeps per vehicle and sample of a kept run: p, v, a, u (float64) and
the mode (int8) (:func:`platoonlab.sim.engine.run_plan`); with the safety supervisor on,
:data:`BYTES_SAFETY` more."""
BYTES_SAFETY = 8
"""Bytes of the supervisor's trace u_nominal - u per vehicle and kept sample."""
BYTES_PER_STEP = 3 * 8
"""Bytes per sample whatever is kept: the leader's command u_0, the time axis, and the
leader profile's own time grid (:mod:`platoonlab.scenario`)."""
BYTES_HISTORY = 4 * 8
"""Bytes of the delay ring per vehicle and ring slot: the p, v, a, u history."""
BYTES_IN_FLIGHT = 7 * 8
"""Bytes per link and packet slot in flight (state, stamps, sequence, liveness)."""


@dataclass(frozen=True)
class MemoryEstimate:
    """What one batch of runs of a config will hold [B], before it is built."""

    steps: int  # integration steps
    vehicles: int
    runs: int
    trajectories: int  # kept samples (0 unless kept), output tables included [B]
    history: int  # delay rings and packets in flight [B]
    ring: int  # slots of the delay history per vehicle
    per_step: int  # leader command and time axis [B]

    @property
    def total(self) -> int:
        return self.trajectories + self.history + self.per_step


def memory_estimate(
    config: Config, runs: int = 1, *, keep: bool = True, per_sample: int = 0
) -> MemoryEstimate:
    """Memory of simulating ``runs`` runs of ``config`` (``keep``: with their trajectories;
    ``per_sample``: further bytes per vehicle and sample the caller adds, e.g. its output
    table). Computed from the config alone, without allocating anything."""
    dt = config.sim.dt
    steps = round(config.sim.duration / dt)
    n = config.n
    samples = steps + 1
    comms = config.comms
    delays = [comms.delay] + [ln.delay for ln in comms.links if ln.delay is not None]
    ring = math.ceil(max(delays) / dt) + 2
    n_links = len(config.topology.links())
    rate = comms.rate
    period = 1.0 / rate if rate else dt
    span = max(delays) + _jitter_span(comms)
    flight = min(4096, max(4, math.ceil(span / period) + 4))
    # The lockstep kernel holds the rings of a block of 64 runs at once.
    live_runs = min(runs, 64)
    if config.safety.active(runtime=False):
        per_sample += BYTES_SAFETY
    return MemoryEstimate(
        steps=steps,
        vehicles=n,
        runs=runs,
        trajectories=runs * samples * n * (BYTES_KEPT + per_sample) if keep else 0,
        history=live_runs * (ring * n * BYTES_HISTORY + n_links * flight * BYTES_IN_FLIGHT),
        ring=ring,
        per_step=samples * BYTES_PER_STEP,
    )


def _jitter_span(comms: Any) -> float:
    """A high quantile of the extra delay of ``comms.jitter`` and of every link's [s]
    (:func:`platoonlab.comms.channel.jitter_span`)."""
    jits = [comms.jitter] + [ln.jitter for ln in comms.links]
    return max(
        (
            float(models.jitter(j.dist).span(models.jitter(j.dist).pack(j)))
            for j in jits
            if j is not None
        ),
        default=0.0,
    )


def check_memory(
    config: Config, runs: int = 1, *, keep: bool = True, per_sample: int = 0
) -> MemoryEstimate:
    """:func:`memory_estimate`, raising :class:`SimulationError` when it is more than
    :func:`platoonlab.bounds.memory_limit` allows; the message names the largest part."""
    est = memory_estimate(config, runs, keep=keep, per_sample=per_sample)
    limit = bounds.memory_limit()
    if est.total <= limit:
        return est
    need, allowed = bounds.human_bytes(est.total), bounds.human_bytes(limit)
    if est.history > est.trajectories and est.history > est.per_step:
        what = f"comms.delay / sim.dt: a delay history of {est.ring} steps"
        fix = "raise sim.dt or shorten the delay"
    else:
        what = f"sim.duration / sim.dt: {est.steps} steps x {est.vehicles} vehicles"
        if runs > 1:
            what += f" x {runs} runs"
        fix = "shorten sim.duration, raise sim.dt or simulate fewer vehicles"
    raise SimulationError(
        f"{what} need about {need}, more than the {allowed} allowed (half the memory"
        f" available; PLATOONLAB_MEMORY_LIMIT overrides): {fix}"
    )
