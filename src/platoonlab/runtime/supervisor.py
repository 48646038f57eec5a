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
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydantic import BaseModel

from platoonlab.config import Config
from platoonlab.control.base import BoolArray, FloatArray
from platoonlab.modes import VehicleMode
from platoonlab.runtime.fusion import Estimate
from platoonlab.scenario import leader_profile

DEFAULT_CONTROL_RATE = 10.0
"""Controller rate on the platform when ``controller.rate`` is unset [Hz] (the paper's)."""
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
    """u_0(t) of ``[[leader.segments]]`` (held per ``sim.dt``), brake-to-stop applied."""

    def __init__(self, config: Config) -> None:
        self.profile = leader_profile(config)
        self.dt = config.sim.dt
        self.at_rest = False

    def __call__(self, t: float, v: float) -> float:
        prof = self.profile
        if t >= prof.brake_start:
            self.at_rest = self.at_rest or v <= STOPPED_SPEED
            return 0.0 if self.at_rest else prof.brake_value
        k = int(t / self.dt + 1e-9)
        return float(prof.u[k]) if k < prof.u.size else 0.0


@dataclass(frozen=True)
class Beacon:
    """A neighbour's state as delivered to the controller (platform time ``t`` [s])."""

    t: float
    p: float  # [m]
    v: float  # [m/s]
    a: float  # [m/s^2]
    u: float  # [m/s^2]


@dataclass(frozen=True)
class Decision:
    """What one control tick decided."""

    mode: VehicleMode
    u: float  # commanded acceleration [m/s^2]
    known: BoolArray  # the view's known[] (own entry and fresh neighbours)
    stale: tuple[int, ...]  # neighbours whose data is missing or older than the timeout


class Supervisor:
    """The mode supervisor of vehicle ``index``, with its controller and fallback packed as
    the simulator packs them."""

    def __init__(self, config: Config, index: int) -> None:
        self.config = config
        self.i = index
        self.n = config.n
        self.veh = config.vehicles[index]
        self.nbrs = np.array(config.topology.neighbors[index], dtype=np.int64)
        self.timeout = neighbor_timeout(config)
        self.leader = LeaderCommand(config) if index == 0 else None
        self.predict = config.comms.stale == "predict"
        self.cls = config.controller_cls
        self.gains: BaseModel = self.veh.gains
        self.params: FloatArray = self.cls.pack(self.veh.gains, self.veh, config)
        self.mem = np.zeros(max(1, int(getattr(self.cls, "memory", 0))))
        self.fb_cls = config.fallback_cls
        self.fb_params: FloatArray = self.fb_cls.pack(config.fallback_gains, self.veh, config)
        self.fb_mem = np.zeros(max(1, int(getattr(self.fb_cls, "memory", 0))))
        self.headway = np.array([v.headway for v in config.vehicles])
        self.standstill = np.array([v.standstill for v in config.vehicles])
        self.length = np.array([v.length for v in config.vehicles])
        self._warm_up()

    def _law(self, cls: Any, params: FloatArray, mem: FloatArray, view: tuple[Any, ...]) -> float:
        p, v, a, u, known, gap, gap_rate, dt = view
        return float(
            cls.law(self.i, self.nbrs, p, v, a, u, known, gap, gap_rate,
                    self.headway, self.standstill, self.length, params, mem, dt)
        )  # fmt: skip

    def _warm_up(self) -> None:
        # Load the compiled laws now, not at the first control tick.
        z, known = np.zeros(self.n), np.zeros(self.n, dtype=np.bool_)
        view = (z, z, z, z, known, 1.0, 0.0, 0.1)
        self._law(self.cls, self.params, self.mem.copy(), view)
        self._law(self.fb_cls, self.fb_params, self.fb_mem.copy(), view)

    def set_gains(self, gains: BaseModel) -> None:
        """Use validated ``gains`` (the controller's ``Params``) from the next tick on."""
        self.gains = gains
        self.params = self.cls.pack(gains, self.veh, self.config)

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
    ) -> Decision:
        """One control tick at platform time ``t`` [s] (``dt`` since the previous one).

        ``est`` is the newest fused estimate (its gap, gap rate and speed feed ACC, STOP
        and the leader), ``own`` the estimate the law uses for the own entries (``est``
        delayed by Δ), ``u_own`` the previous command, ``newest`` the newest delivered
        beacon per neighbour.
        """
        n, i = self.n, self.i
        p, v, a, u = np.zeros(n), np.zeros(n), np.zeros(n), np.zeros(n)
        known = np.zeros(n, dtype=np.bool_)
        p[i], v[i], a[i], u[i] = own.p, own.v, own.a, u_own
        known[i] = True
        stale = []
        for j in (int(x) for x in self.nbrs):
            b = newest.get(j)
            if b is None or t - b.t > self.timeout:
                stale.append(j)
                continue
            # comms.stale = "predict": extrapolate to t - Δ, the age the law expects.
            h = max(0.0, (t - self.config.delay) - b.t) if self.predict else 0.0
            p[j] = b.p + b.v * h + 0.5 * b.a * h * h
            v[j] = b.v + b.a * h
            a[j], u[j] = b.a, b.u
            known[j] = True
        mode = self._mode(est, stale, running, stopping, estop)
        cmd = 0.0
        if self.leader is not None and mode == VehicleMode.LEADER:
            cmd = self.leader(t, est.v)
        elif mode == VehicleMode.CACC:
            cmd = self._law(self.cls, self.params, self.mem,
                            (p, v, a, u, known, est.gap, est.gap_rate, dt))  # fmt: skip
            if cmd <= 0.0 and est.v <= STOPPED_SPEED and not self.veh.allow_reverse:
                mode = VehicleMode.STOPPED
        elif mode == VehicleMode.ACC:
            only = np.zeros(n, dtype=np.bool_)
            only[i] = True
            v_acc = np.zeros(n)
            v_acc[i] = est.v
            cmd = self._law(self.fb_cls, self.fb_params, self.fb_mem,
                            (p, v_acc, a, u, only, est.gap, est.gap_rate, dt))  # fmt: skip
        return Decision(mode, cmd, known, tuple(stale))

    def _mode(  # noqa: PLR0911 (a precedence list reads best as early returns)
        self, est: Estimate, stale: list[int], running: bool, stopping: bool, estop: bool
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
