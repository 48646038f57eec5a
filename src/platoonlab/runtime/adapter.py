"""The hardware adapter interface (plant side of a vehicle process) and the simulated plant.

A vehicle process talks to its vehicle only through a :class:`HardwareAdapter`, chosen by
``[runtime] adapter`` (or ``adapters = {"2" = "..."}`` per vehicle) from :data:`ADAPTERS`:

- :meth:`~HardwareAdapter.step` — the *plant* node: advance the vehicle to platform time
  ``t`` (the simulated plant integrates; a real robot moves by itself and does nothing);
- :meth:`~HardwareAdapter.command` — the low-level loop's output: the commanded
  acceleration ``u`` [m/s²] and the speed reference ``v_ref`` [m/s] it integrates to;
- :meth:`~HardwareAdapter.read` — the *sensors* node: odometry (distance travelled [m]
  and speed [m/s]), IMU (longitudinal acceleration [m/s²]) and the range sensor (gap to the
  vehicle ahead [m], NaN when it sees nothing).

How a ROS robot plugs in (the paper's Magni; the ROS 1 bridge registers ``"ros1"``): the
adapter sends ``v_ref`` as ``geometry_msgs/Twist`` (``linear.x`` = ``v_ref``, all else 0)
on the robot's ``cmd_vel``; it reads ``nav_msgs/Odometry`` (distance travelled along the
line from ``pose.pose.position``, speed ``twist.twist.linear.x``), ``sensor_msgs/Imu``
(``linear_acceleration.x``) and the range to the robot ahead from the front sector of
``sensor_msgs/LaserScan`` minus the LIDAR's offset behind the front bumper. The adapter
stamps readings with platform time (``clock.now()``), never with ROS time. Register it with
``register_adapter("ros1", factory)``; ``factory(config, index, bus, clock)`` returns it.
"""

from __future__ import annotations

import importlib
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from platoonlab.comms.rng import run_seed
from platoonlab.config import Config
from platoonlab.errors import ConfigError
from platoonlab.maneuver.plan import RANGE_MAX
from platoonlab.model.lag import lag_step, zoh_scalar
from platoonlab.modes import VehicleMode
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received
from platoonlab.runtime.clock import PlatformClock
from platoonlab.runtime.validate import Bounds, State, StateCheck
from platoonlab.runtime.world import has_maneuvers, initial_world, traffic_bounds, traffic_lengths
from platoonlab.step import faults

FAULT_EPS = 1e-3
"""Tolerance of a fault window's edges is ``1e-9 * FAULT_EPS`` [s] on the platform."""


@dataclass(frozen=True)
class Readings:
    """One reading of the sensors at platform time ``t`` [s]."""

    t: float
    odom_p: float  # distance travelled [m]
    odom_v: float  # speed [m/s]
    imu_a: float  # acceleration [m/s^2]
    gap: float  # range to the vehicle ahead [m]; NaN when lost


class HardwareAdapter(Protocol):
    """The plant side of a vehicle process (see the module docstring)."""

    def step(self, t: float) -> None: ...

    def command(self, t: float, u: float, v_ref: float) -> None: ...

    def read(self, t: float) -> Readings: ...

    def close(self) -> None: ...


AdapterFactory = Callable[[Config, int, Bus, PlatformClock], HardwareAdapter]
ADAPTERS: dict[str, AdapterFactory] = {}
"""Registry: adapter name -> ``factory(config, index, bus, clock)``."""


def register_adapter(name: str, factory: AdapterFactory) -> None:
    """Make ``factory`` available as ``[runtime] adapter = name``."""
    ADAPTERS[name] = factory


def adapter_name(config: Config, index: int) -> str:
    """The adapter vehicle ``index`` uses (``runtime.adapters`` overrides ``adapter``)."""
    rt = config.runtime
    for key in rt.adapters:
        if not key.isdigit() or int(key) >= config.n:
            raise ConfigError(f"runtime.adapters.{key}: not a vehicle index (0..{config.n - 1})")
    return rt.adapters.get(str(index), rt.adapter)


ADAPTER_MODULES: dict[str, str] = {"ros1": "platoonlab.ros1.adapter"}
"""Adapters that register themselves when their module is imported (loaded on first use)."""


def _factory(name: str) -> AdapterFactory | None:
    if name not in ADAPTERS and name in ADAPTER_MODULES:
        importlib.import_module(ADAPTER_MODULES[name])
    if name not in ADAPTERS and ":" in name:  # "package.module:factory"
        module, _, attr = name.rpartition(":")
        try:
            found = getattr(importlib.import_module(module), attr, None)
        except ImportError:
            found = None
        if callable(found):
            ADAPTERS[name] = found
    return ADAPTERS.get(name)


def open_adapter(config: Config, index: int, bus: Bus, clock: PlatformClock) -> HardwareAdapter:
    """The adapter of vehicle ``index``: a name in :data:`ADAPTERS` (or
    :data:`ADAPTER_MODULES`), or ``"package.module:factory"``."""
    name = adapter_name(config, index)
    factory = _factory(name)
    if factory is None:
        where = (
            f"runtime.adapters.{index}"
            if str(index) in config.runtime.adapters
            else ("runtime.adapter")
        )
        raise ConfigError(f"{where}: unknown adapter {name!r} (known: {', '.join(ADAPTERS)})")
    return factory(config, index, bus, clock)


@dataclass(frozen=True)
class Body:
    """A vehicle's truth as the simulated world holds it: sampled at ``t`` [s]."""

    t: float
    p: float  # front bumper [m]
    v: float  # [m/s]
    a: float  # [m/s^2]
    lane: int
    length: float  # [m]
    slot: int  # platoon vehicle index; -1 for traffic

    def at(self, t: float) -> float:
        """The front bumper extrapolated to ``t`` with v and a (never backwards past rest)."""
        dt = max(0.0, t - self.t)
        if self.a < 0 and self.v + self.a * dt < 0:  # it comes to rest within dt
            dt = -self.v / self.a
        return self.p + self.v * dt + 0.5 * self.a * dt * dt


def range_ahead(
    t: float, p: float, lane: int, slot: int, bodies: list[Body], *, tracks: bool = False
) -> float:
    """The true range [m] of a vehicle at ``p`` in ``lane`` (platoon ``slot``) at ``t`` to the
    body it senses among ``bodies`` (the maneuver design's rules, as
    :mod:`platoonlab.maneuver.sensing`): the nearest body of its lane whose front is ahead,
    ``gap = p_ahead - length_ahead - p``; a joiner in lane 1 (``tracks``) the nearest lane-0
    platoon vehicle ahead of its slot. ``inf`` when there is none."""
    best = math.inf
    if not tracks:
        for b in bodies:
            pb = b.at(t)
            if b.lane == lane and pb >= p:
                best = min(best, pb - b.length - p)
        return best
    ahead = [b for b in bodies if b.lane == 0 and 0 <= b.slot < slot]
    if not ahead:
        return best
    b = max(ahead, key=lambda x: x.slot)
    return b.at(t) - b.length - p


class SimAdapter:
    """A simulated vehicle: the exact ZOH lag (eq. ``vehicel_model``) stepped in real time.

    Publishes its ground truth (with its lane) on ``vehicle/<i>/truth`` at ``[runtime]
    truth_rate`` (the plant itself steps at every low-level tick) and measures the gap from
    the truth of the vehicle ahead, extrapolated to now with its speed and acceleration; a
    body whose truth is older than ``[runtime] gap_timeout`` or the heartbeat timeout,
    whichever is longer, has vanished; an implausible truth (:mod:`~.validate`) is ignored.
    Without ``[[maneuvers]]`` the vehicle ahead is the predecessor ``i - 1`` and the range is
    lost (NaN) when it has vanished. With them the sensing is lane-aware
    (:func:`range_ahead`, the maneuver design's rules): a lane-0 vehicle sees the nearest
    lane-0 body ahead, platoon vehicle or traffic (:mod:`~.traffic`), a joiner in lane 1
    the nearest lane-0 platoon vehicle ahead of its slot, a leaver in lane 1 the nearest
    lane-1 body ahead, and with nothing within
    :data:`~platoonlab.maneuver.RANGE_MAX` the reading is ``RANGE_MAX`` (a radar's range).
    The vehicle process sets the lane (:meth:`SimAdapter.set_lane`). Sensor noise
    and bias from ``[sensors]``; the range reading then goes through the radar faults of
    ``[[faults]]`` (:func:`platoonlab.step.faults.radar`, the simulator's stage; a spoof is
    applied to the received beacon by :class:`~platoonlab.runtime.supervisor.Supervisor`).
    """

    def __init__(self, config: Config, index: int, bus: Bus, clock: PlatformClock) -> None:
        self.config = config
        self.index = index
        self.bus = bus
        self.clock = clock
        veh = config.vehicles[index]
        self.tau = veh.tau
        pos, speeds, lanes = initial_world(config)
        self.p0 = float(pos[index])
        self.p, self.v, self.a, self.u = self.p0, float(speeds[index]), 0.0, 0.0
        self.lane = int(lanes[index])
        self.lane_aware = has_maneuvers(config)
        self.joiner = any(m.kind == "join" and m.vehicle == index for m in config.maneuvers)
        self.traffic_length = traffic_lengths(config)
        self.t = 0.0
        self.rng = np.random.default_rng([config.comms.seed, 7919, index])
        self.key = keys.vehicle(config.runtime.platoon_id, index, "truth")
        # The simulated world keeps the predecessor's body where its last truth says it
        # goes, so that a process that stalls on a loaded machine does not blind its
        # follower's radar; only a silent predecessor (dead: no truth for the heartbeat
        # timeout) vanishes.
        rt = config.runtime
        self.lost_after = max(rt.gap_timeout, rt.heartbeat_timeout * rt.time_scale)
        # Ground truth every 1 / truth_rate [s] (its first step included): the follower
        # extrapolates it with v and a, exact to jerk * period^3 / 6 (2e-4 m at 10 Hz and
        # 1 m/s^3, a hundredth of the paper's 0.02 m LIDAR noise).
        self.truth_rate = rt.truth_rate
        self._next_truth = -math.inf
        self._bodies: dict[tuple[str, int], Body] = {}  # ("vehicle" | "traffic", index)
        self._checks = {j: StateCheck(Bounds.of(config, j)) for j in range(config.n)}
        self._traffic_checks = {k: StateCheck(traffic_bounds(config)) for k in self.traffic_length}
        self._lock = threading.Lock()
        self.faults = faults.pack(config)
        self._held = np.full((config.n, 2), np.nan)  # a stuck reading and its fault's start
        self._seed = run_seed(config.comms.seed)
        self._reads = 0
        pid = config.runtime.platoon_id
        if self.lane_aware:
            bus.subscribe(keys.vehicles(pid, "truth"), self._rx)
            if self.traffic_length:
                bus.subscribe(keys.traffics(pid, "truth"), self._rx)
        elif index > 0:
            bus.subscribe(keys.vehicle(pid, index - 1, "truth"), self._rx)

    def set_lane(self, lane: int) -> None:
        """The vehicle is in ``lane`` (0, 1) for the physics from now on (its truth says so)."""
        self.lane = lane

    def _rx(self, rec: Received) -> None:
        m = rec.msg
        k = keys.traffic_index(rec.key)
        j = rec.vehicle
        if k is not None:
            check, length, slot, name = (
                self._traffic_checks.get(k),
                self.traffic_length.get(k),
                -1,
                "traffic",
            )
        elif j is not None and j != self.index and j == int(m.vehicle) and 0 <= j < self.config.n:
            check, length, slot, name = (
                self._checks[j],
                self.config.vehicles[j].length,
                j,
                "vehicle",
            )
            k = j
        else:
            return
        lane = int(m.lane)
        if check is None or length is None or lane not in (0, 1):
            return
        state = State(float(m.t), float(m.p), float(m.v), float(m.a), float(m.u), float(m.gap))
        with self._lock:
            if check(state, self.clock.at(rec.rx_ns)):
                self._bodies[name, k] = Body(state.t, state.p, state.v, state.a, lane, length, slot)

    def step(self, t: float) -> None:
        """Advance the exact ZOH solution from the previous step to ``t`` and send truth."""
        dt = t - self.t
        if dt > 0:
            c = zoh_scalar(self.tau, dt)
            self.p, self.v, self.a = lag_step(self.p, self.v, self.a, self.u, *c)
            self._limits()
            self.t = t
        if self.t < self._next_truth - 1e-9:
            return
        # the next sample on the grid k / truth_rate after this one (a stall skips samples)
        self._next_truth = (math.floor(self.t * self.truth_rate + 1e-6) + 1) / self.truth_rate
        self.bus.send(
            self.key,
            "VehicleState",
            vehicle=self.index,
            t=self.t,
            p=self.p,
            v=self.v,
            a=self.a,
            u=self.u,
            gap=self._true_gap(self.t),
            mode=VehicleMode.IDLE,  # ground truth: no supervisor
            lane=self.lane,
        )

    def _limits(self) -> None:
        veh = self.config.vehicles[self.index]
        if not veh.allow_reverse and self.v < 0.0:
            self.v = 0.0
            self.a = max(self.a, 0.0)
        if veh.max_speed is not None and self.v > veh.max_speed:
            self.v = veh.max_speed
            self.a = min(self.a, 0.0)

    def command(self, t: float, u: float, v_ref: float) -> None:  # noqa: ARG002
        self.u = u  # the simulated powertrain takes the acceleration; v_ref is for robots

    def _true_gap(self, t: float) -> float:
        with self._lock:
            bodies = [b for b in self._bodies.values() if t - b.t <= self.lost_after]
        if not self.lane_aware:
            ahead = [b for b in bodies if b.slot == self.index - 1]
            return ahead[0].at(t) - ahead[0].length - self.p if ahead else math.nan
        tracks = self.lane == 1 and self.joiner
        gap = range_ahead(t, self.p, self.lane, self.index, bodies, tracks=tracks)
        return min(gap, RANGE_MAX)

    def read(self, t: float) -> Readings:
        s = self.config.sensors
        n = self.rng.standard_normal(3)
        gap = self._true_gap(t)
        if math.isfinite(gap) and gap < RANGE_MAX:  # RANGE_MAX: nothing within range
            gap = gap + s.gap_bias + s.gap_noise * float(n[2])
        if self.index > 0:
            gap = float(
                faults.radar(
                    self.faults, self.index, t, FAULT_EPS, gap, self._held, 0, self._seed,
                    self._reads,
                )
            )  # fmt: skip
        self._reads += 1
        return Readings(
            t=t,
            odom_p=self.p - self.p0,
            odom_v=self.v + s.speed_bias + s.speed_noise * float(n[0]),
            imu_a=self.a + s.accel_bias + s.accel_noise * float(n[1]),
            gap=gap,
        )

    def close(self) -> None:
        return None


def _sim(config: Config, index: int, bus: Bus, clock: PlatformClock) -> HardwareAdapter:
    return SimAdapter(config, index, bus, clock)


register_adapter("sim", _sim)

__all__ = [
    "ADAPTERS",
    "HardwareAdapter",
    "Readings",
    "SimAdapter",
    "open_adapter",
    "register_adapter",
]
