"""The supervisor of a vehicle's modes: each control tick's view arrays, mode and command
(pure, no I/O). It decides who commands the vehicle (the law, the fallback, a stop); the
control law itself is the registered controller's.

:meth:`Supervisor.decide` builds the arrays the controller's Numba ``law`` reads
exactly as the simulator does (see :mod:`platoonlab.control.base`): length ``N``, own
entries from fusion (delayed by Δ when ``controller.delay_own_state``), neighbours' from
their newest delivered beacon, ``known[j]`` false for a neighbour whose data is missing or
older than the timeout. Modes (:class:`~platoonlab.modes.VehicleMode`, the simulator's
codes too), by precedence:

``ESTOP``   the GCS e-stop (latched by the caller);
``STOP``    the GCS stop, or a follower with stale neighbours *and* no range reading;
``IDLE``    before platform time 0;
``LEADER``  vehicle 0 follows u_0(t) of ``[[leader.segments]]``;
``CACC``    every neighbour fresh: the ``[controller]`` law;
``STOPPED`` as ``CACC``, at rest (estimated speed below :data:`STOPPED_SPEED`) with the law
            asking for u <= 0 and ``allow_reverse`` off: the simulator's no-reverse hold,
            named as the simulator names it;
``ACC``     a neighbour stale, the range sensor fine: the ``[fallback]`` law on the own
            speed, ``gap`` and ``gap_rate`` only.

Under ``ESTOP`` and ``STOP`` the low-level loop brakes; the command returned is then 0.

The safety supervisor (``[safety]``, on in the runtime unless ``enabled = false``): in
``CACC``, ``STOPPED`` and ``ACC`` the command then passes the simulator's stage
:func:`platoonlab.step.safety.supervise` on the fused gap, gap rate, own speed and
acceleration and the predecessor's newest beacon; :attr:`Decision.departure` is its
u_nominal - u (0 when it let the law through), which the vehicle reports as an alarm.

The gap check (``[gap_check]``, :mod:`platoonlab.step.gapcheck`, on with ``[[faults]]``):
before the law, the simulator's stage :func:`platoonlab.step.gapcheck.check` on the raw
range reading and the predecessor's newest beacon minus the fused own position. The law,
the fallback and the safety stage then get the trusted gap; with no trusted source the
vehicle stops (``STOP``, latched). A ``spoof`` fault of ``[[faults]]`` is applied here, to
the predecessor's position as received (the radar's faults are the adapter's).
:attr:`Decision.condemned` says what the check has condemned so far.

Maneuvers (``[[maneuvers]]``, :mod:`~.maneuver`): the links are the union topology's
(:func:`~.world.topology_of`), and each tick takes the vehicle agent's :class:`Steering`
as :func:`platoonlab.step.pipeline.control_step` applies it: the law and the fallback get
the effective arrays ``headway_eff = w headway``, ``standstill_eff = w standstill + e``,
``length_eff = w length``; a link the agent does not listen to is off (its neighbour is not
``known`` and never makes the view stale; the safety stage never uses its data); with
``trust_pred_accel`` false the safety stage gets ``a_pred = NaN``; a finite ``override``
replaces the command after the law and the safety stage; the safety stage hears the
nearest slot ahead still in the platoon (:attr:`Steering.ahead`, the agent's ``ahead``), as
the pipeline does with ``sup_src`` (:mod:`platoonlab.step.maneuvers`): after a leave the
fixed ``i - 1``'s link is off and its acceleration unused, and the barrier would hold the
rear vehicle about 1.5 m behind the closed gap for good (the leave never completes).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from pydantic import BaseModel

from platoonlab.config import Config
from platoonlab.control.base import BoolArray, FloatArray
from platoonlab.modes import VehicleMode
from platoonlab.runtime.fusion import Estimate
from platoonlab.runtime.world import topology_of
from platoonlab.scenario import leader_profile
from platoonlab.step import faults, gapcheck, safety, stages
from platoonlab.step.laws import LawAddress
from platoonlab.step.pipeline import compiled_command

DEFAULT_CONTROL_RATE = 10.0
"""Controller rate on the platform when ``controller.rate`` is unset [Hz] (the paper's)."""
SPOOF_EPS = 1e-3
"""Tolerance of a fault window's edges is ``1e-9 * SPOOF_EPS`` [s] on the platform."""
STOPPED_SPEED = 0.01
"""Below this estimated speed a braking vehicle counts as stopped [m/s]."""


def control_rate(config: Config) -> float:
    """The controller rate of the platform [Hz]."""
    return config.controller.rate or DEFAULT_CONTROL_RATE


def beacon_rate(config: Config) -> float:
    """The V2V beacon rate [Hz]."""
    return config.comms.rate or control_rate(config)


def neighbor_timeout(config: Config) -> float:
    """Age after which neighbour data is stale [s]: ``comms.timeout``, else 5 beacons."""
    return config.comms.timeout or 5.0 / beacon_rate(config)


class LeaderCommand:
    """u_0(t) of ``[[leader.segments]]`` (held per ``sim.dt``), brake-to-stop applied
    (:func:`platoonlab.step.stages.leader_command`, the simulator's stage)."""

    def __init__(self, config: Config) -> None:
        self.profile = leader_profile(config)
        self.dt = config.sim.dt
        self.at_rest = False

    def __call__(self, t: float, v: float) -> float:
        prof = self.profile
        k = int(t / self.dt + 1e-9)
        u_t = float(prof.u[k]) if 0 <= k < prof.u.size else 0.0
        u, self.at_rest = stages.leader_command(
            t, self.dt, prof.brake_start, prof.brake_value, v <= STOPPED_SPEED, self.at_rest, u_t
        )
        return float(u)


@dataclass(frozen=True)
class Beacon:
    """A neighbour's state as delivered to the controller (platform time ``t`` [s])."""

    t: float
    p: float  # [m]
    v: float  # [m/s]
    a: float  # [m/s^2]
    u: float  # [m/s^2]


@dataclass(frozen=True)
class Steering:
    """What a vehicle's maneuver agent sets for one tick (see the module docstring)."""

    weights: FloatArray  # (N,) w[i, :]
    extra: FloatArray  # (N,) e[i, :] [m]
    listens: BoolArray  # (N,) does i use neighbour j's data
    override: float = math.nan  # [m/s^2]; NaN: none
    trust_pred_accel: bool = True
    ahead: int | None = None  # the nearest present slot ahead (None: i - 1)


@dataclass(frozen=True)
class Decision:
    """What one control tick decided."""

    mode: VehicleMode
    u: float  # commanded acceleration [m/s^2]
    known: BoolArray  # the view's known[] (own entry and fresh neighbours)
    stale: tuple[int, ...]  # neighbours whose data is missing or older than the timeout
    departure: float = 0.0  # u_nominal - u of the safety supervisor [m/s^2] (0: not acting)
    condemned: tuple[str, ...] = ()  # what the gap check condemned: "radar", "v2v", "safe stop"


class Supervisor:
    """The mode supervisor of vehicle ``index``, with its controller and fallback packed as
    the simulator packs them, and the simulator's view and law stages
    (:func:`platoonlab.step.stages.neighbour_view`, :func:`~platoonlab.step.stages.command`).
    """

    def __init__(self, config: Config, index: int) -> None:
        self.config = config
        self.i = index
        n = self.n = config.n
        self.veh = config.vehicles[index]
        self.nbrs = np.array(topology_of(config).neighbors[index], dtype=np.int64)
        self.fb_nbr = np.maximum(np.arange(n, dtype=np.int64) - 1, 0)
        self.timeout = neighbor_timeout(config)
        self.leader = LeaderCommand(config) if index == 0 else None
        self.predict = config.comms.stale == "predict"
        # neighbours are extrapolated to the time of the own entries the law gets
        self.horizon = config.delay if config.controller.delay_own_state else 0.0
        self.cls = config.controller_cls
        self.gains: BaseModel = self.veh.gains
        own = self.cls.pack(self.veh.gains, self.veh, config)
        self.params: FloatArray = np.zeros(n * own.size)
        self.params[index * own.size : (index + 1) * own.size] = own
        self.pbuf = np.zeros(own.size)
        self.mem = np.zeros((n, max(1, int(getattr(self.cls, "memory", 0)))))
        self.mbuf = np.zeros(self.mem.shape[1])
        self.fb_cls = config.fallback_cls
        fb = self.fb_cls.pack(config.fallback_gains, self.veh, config)
        self.fb_params = np.zeros((n, fb.size))
        self.fb_params[index] = fb
        self.fpbuf = np.zeros(fb.size)
        self.fb_mem = np.zeros((n, max(1, int(getattr(self.fb_cls, "memory", 0)))))
        self.fmbuf = np.zeros(self.fb_mem.shape[1])
        self.headway = np.array([v.headway for v in config.vehicles])
        self.standstill = np.array([v.standstill for v in config.vehicles])
        self.length = np.array([v.length for v in config.vehicles])
        # the effective arrays the law gets (the configured ones without maneuvers)
        self.h_eff, self.d_eff, self.l_eff = (
            x.copy() for x in (self.headway, self.standstill, self.length)
        )
        self.on = np.ones(self.nbrs.size, dtype=np.bool_)  # the receive links' mask
        self.link_of = {int(j): lk for lk, j in enumerate(self.nbrs)}
        self.no_apred = False
        # the held data of this receiver's links, one per neighbour: p, v, a, u at rx_ts
        self.rx = np.zeros((self.nbrs.size, 4))
        self.rx_ts = np.full(self.nbrs.size, -math.inf)
        self.safety = config.safety.active(runtime=True) and index > 0
        ll_rate = config.lowlevel.rate
        jerk = config.lowlevel.jerk_limit
        self.sf = safety.vehicle_rows(
            config, 1.0 / control_rate(config), 1.0 / ll_rate,
            jerk / ll_rate if jerk is not None else math.inf, config.sim.dt,
        ) if self.safety else np.zeros((n, len(safety.COLUMNS)))  # fmt: skip
        pred = [lk for lk, j in enumerate(int(x) for x in self.nbrs) if j == index - 1]
        self.pred_link = pred[0] if pred else -1
        self.safety_link = self.pred_link  # the predecessor the safety stage hears
        self.gap_check = config.gap_check.active(faults=bool(config.faults)) and index > 0
        self.gp = gapcheck.vehicle_rows(config)
        self.gs = gapcheck.fresh_state(n)
        self.fl = faults.pack(config)
        self._command = compiled_command()
        self._law = LawAddress(self.cls.law)
        self._fb_law = LawAddress(self.fb_cls.law)
        self._warm_up()

    def _warm_up(self) -> None:
        # Load the compiled stages and laws now, not at the first control tick.
        own = Estimate(0.0, 0.0, 0.0, 0.0, 1.0, 0.0)
        for stale in (False, True):
            self._tick(0.0, own, own, 0.0, stale, 0.1, commit=False)

    def set_gains(self, gains: BaseModel) -> None:
        """Use validated ``gains`` (the controller's ``Params``) from the next tick on."""
        own = self.cls.pack(gains, self.veh, self.config)
        self.gains = gains
        self.params[self.i * own.size : (self.i + 1) * own.size] = own

    def _view(self, t: float, own: Estimate, u_own: float, newest: Mapping[int, Beacon]) -> bool:
        n, i = self.n, self.i
        self.vp, self.vv, self.va, self.vu = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        self.known = np.zeros(n, dtype=np.bool_)
        for lk, j in enumerate(int(x) for x in self.nbrs):
            b = newest.get(j)
            if b is not None:
                self.rx[lk] = (b.p, b.v, b.a, b.u)
                self.rx_ts[lk] = b.t
        stale = bool(
            stages.neighbour_view(
                t, 0, self.nbrs.size, self.nbrs, self.rx, self.rx_ts, self.timeout,
                self.predict, self.horizon, self.vp, self.vv, self.va, self.vu, self.known,
                self.on,
            )
        )  # fmt: skip
        for j in self.nbrs[~self.known[self.nbrs]]:
            # a neighbour never heard from (age inf) or stale: no extrapolated garbage
            self.vp[j] = self.vv[j] = self.va[j] = self.vu[j] = 0.0
        self.vp[i], self.vv[i], self.va[i], self.vu[i] = own.p, own.v, own.a, u_own
        self.known[i] = True
        if self.pred_link >= 0:  # a spoofed position (an injected fault)
            self.vp[i - 1] += faults.v2v_offset(self.fl, i, t, SPOOF_EPS)
        return stale

    def check_gap(self, t: float, dt: float, raw_gap: float, est: Estimate) -> float:
        """The gap check's trusted gap [m] at tick ``t`` (``dt`` since the last) from the
        raw range reading and the predecessor's held beacon; NaN: no trusted source. The
        gap rate is the beacon's speed minus the own when the beacon is fresh, else the
        fused one."""
        lk, i = self.pred_link, self.i
        off = faults.v2v_offset(self.fl, i, t, SPOOF_EPS)
        b, age = gapcheck.v2v_gap(self.rx, lk, t, self.rx_ts, off, est.p, self.length[i - 1])
        rate = est.gap_rate
        if lk >= 0 and age <= self.gp[i, gapcheck.MAX_AGE]:
            rate = float(self.rx[lk, 1] + self.rx[lk, 2] * age - est.v)
        if not math.isfinite(rate):
            rate = 0.0
        gap = float(gapcheck.check(i, self.gp, self.gs, t, dt, raw_gap, b, age, rate))
        if lk >= 0 and math.isfinite(gap) and gapcheck.v2v_condemned(self.gs, i):
            self.vp[i - 1] = self.vp[i] + self.length[i - 1] + gap
        return gap

    def condemned(self) -> tuple[str, ...]:
        """What the gap check has condemned so far."""
        return tuple(
            what for col, what in gapcheck.SOURCES if not math.isnan(float(self.gs[self.i, col]))
        )

    def _tick(
        self, t: float, est: Estimate, own: Estimate, u_own: float, stale: bool, dt: float,
        *, commit: bool = True,
    ) -> float:  # fmt: skip
        if not commit:  # a throw-away view (the warm-up)
            self._view(t, own, u_own, {})
        now = np.array([est.p, est.v, est.a])
        mem, fmem = (self.mem, self.fb_mem) if commit else (self.mem.copy(), self.fb_mem.copy())
        return float(
            self._command(
                self._law, self._fb_law, self.i, stale, self.nbrs, 0, self.nbrs.size, self.fb_nbr,
                self.vp, self.vv, self.va, self.vu, self.known, now, est.gap, est.gap_rate,
                self.h_eff, self.d_eff, self.l_eff, self.params, self.pbuf,
                mem, self.mbuf, self.fb_params, self.fpbuf, fmem, self.fmbuf, dt,
            )
        )  # fmt: skip

    def decide(
        self,
        t: float,
        est: Estimate,
        own: Estimate,
        u_own: float,
        newest: Mapping[int, Beacon],
        *,
        running: bool,
        stopping: bool = False,
        estop: bool = False,
        dt: float = 0.0,
        raw_gap: float = math.nan,
        steering: Steering | None = None,
    ) -> Decision:
        """One control tick at platform time ``t`` [s] (``dt`` since the previous one).

        ``est`` is the newest fused estimate (its gap, gap rate and speed feed ACC, STOP
        and the leader), ``own`` the estimate the law uses for the own entries (``est``
        delayed by Δ), ``u_own`` the previous command, ``newest`` the newest delivered
        beacon per neighbour, ``raw_gap`` the newest range reading before fusion (the gap
        check's source A), ``steering`` the maneuver agent's (None: no maneuvers).
        """
        self.steer(steering)
        stale_any = self._view(t, own, u_own, newest)
        departure = 0.0
        known = self.known.copy()
        stale = tuple(
            int(j) for lk, j in enumerate(self.nbrs) if self.on[lk] and not known[j]
        )  # an off link is not stale
        safe_stop = False
        if self.gap_check and running:
            gap = self.check_gap(t, dt, raw_gap, est)
            safe_stop = not math.isfinite(gap)
            est = dataclasses.replace(est, gap=gap if not safe_stop else est.gap)
        mode = self._mode(est, stale_any, running, stopping or safe_stop, estop)
        cmd = 0.0
        if self.leader is not None and mode == VehicleMode.LEADER:
            cmd = self.leader(t, est.v)
        elif mode in (VehicleMode.CACC, VehicleMode.ACC):
            cmd = self._tick(t, est, own, u_own, stale_any, dt)
            if self.safety:
                u_nom = cmd
                cmd = self.supervise(t, est, u_nom)
                departure = u_nom - cmd
            if steering is not None and not math.isnan(steering.override):
                cmd = steering.override  # after the law and the safety stage
                departure = 0.0  # the supervisor's output is not used: no intervention
            at_rest = cmd <= 0.0 and est.v <= STOPPED_SPEED and not self.veh.allow_reverse
            mode = VehicleMode(stages.mode_code(self.i, stale_any, at_rest))
        condemned = self.condemned() if self.gap_check else ()
        return Decision(mode, cmd, known, stale, departure, condemned)

    def supervise(self, t: float, est: Estimate, u_nom: float) -> float:
        """The safety stage on ``u_nom`` at platform time ``t`` [s]: the simulator's
        :func:`platoonlab.step.safety.supervise` on the fused estimate ``est`` and the
        predecessor's held beacon (its acceleration and age)."""
        lk = self.safety_link
        used = lk >= 0 and bool(self.on[lk])  # never an off link's data
        a_pred = float(self.rx[lk, 2]) if used and not self.no_apred else math.nan
        age = t - float(self.rx_ts[lk]) if used else math.inf
        return float(
            safety.supervise(
                u_nom, self.i, self.sf, est.gap, est.gap_rate, est.v, est.a, a_pred, age
            )
        )

    def steer(self, steering: Steering | None) -> None:
        """Use ``steering``'s effective arrays, link mask and trust from this tick on."""
        if steering is None:
            return
        w = steering.weights
        np.multiply(w, self.headway, out=self.h_eff)
        np.multiply(w, self.standstill, out=self.d_eff)
        self.d_eff += steering.extra
        np.multiply(w, self.length, out=self.l_eff)
        self.on[:] = steering.listens[self.nbrs]
        self.no_apred = not steering.trust_pred_accel
        ahead = steering.ahead
        self.safety_link = self.pred_link if ahead is None else self.link_of.get(ahead, -1)

    def _mode(  # noqa: PLR0911 (a precedence list reads best as early returns)
        self, est: Estimate, stale: bool, running: bool, stopping: bool, estop: bool
    ) -> VehicleMode:
        if estop:
            return VehicleMode.ESTOP
        if stopping:
            return VehicleMode.STOP
        if not running:
            return VehicleMode.IDLE
        if self.leader is not None:
            return VehicleMode.LEADER
        if not stale:
            return VehicleMode.CACC  # STOPPED when the law holds it at rest (decide)
        if math.isfinite(est.gap):
            return VehicleMode.ACC
        return VehicleMode.STOP
