"""Co-simulation: our controllers, channels and sensors; SUMO moves the vehicles.

Per step ``k`` (``t_k = k dt``, SUMO's step length ``dt``):

1. read every platoon vehicle's state from SUMO: position of the front bumper
   ``p = p_0 + odometer`` [m], speed [m/s], acceleration [m/s^2], and its range sensor
   (SUMO's nearest vehicle ahead on the lane, gap bumper to bumper and its rate);
2. :func:`platoonlab.sumo.control.control_step` computes the commands (leader profile,
   channels, sensors, laws, low-level loop) exactly as the native engine does;
3. record ``t_k``; hand every command to SUMO's ``CC`` model as a fixed acceleration
   (:mod:`platoonlab.sumo.cc`) and advance SUMO by one step.

Actuation: the first-order lag ``τ a' + a = u`` (eq. ``vehicel_model``) is CC's own engine
model, ``a_{k+1} = a_k + dt/(τ + dt) (u_k - a_k)`` (backward Euler), and
``v_{k+1} = v_k + a_{k+1} dt``; the position then follows SUMO's step method: ``ballistic``
(default, ``p += (v_k + v_{k+1}) dt / 2``) or ``euler`` (``p += v_{k+1} dt``). Against the
native engine's exact ZOH this lags by about dt/2 and damps slightly more: the
discrepancy is O(dt/τ) relative (see :mod:`platoonlab.sumo.crossval`). A SUMO action step
(``actionStepLength``) is not used: it would hold the command for several steps, which is
what ``controller.rate`` already models on our side.

Drivers (:data:`DRIVERS`): ``platoonlab`` (our laws compute every follower's command) or
``plexe`` (Plexe's own PLOEG or ACC inside CC compute them, fed with the predecessor's
data every step; for cross-validation, see :mod:`platoonlab.sumo.crossval`).
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from types import ModuleType
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from platoonlab.config import Config
from platoonlab.errors import SimulationError
from platoonlab.scenario import LeaderProfile
from platoonlab.sim import metrics as mx
from platoonlab.sim.kernel import CACC, FALLBACK, LEADER, METRICS, STOPPED, KernelPlan
from platoonlab.sim.plan import build
from platoonlab.sim.result import SimulationResult
from platoonlab.sumo import cc
from platoonlab.sumo.backend import libsumo, session
from platoonlab.sumo.control import ControlState, control_step, new_state
from platoonlab.sumo.network import Network, load_network, straight_road
from platoonlab.sumo.routes import ROUTE_ID, write_routes
from platoonlab.sumo.traffic import Traffic, human_vtype

F = npt.NDArray[np.float64]

RADAR_RANGE = 1000.0  # lookahead of the range sensor [m]
REAR_MARGIN = 10.0  # road before the last vehicle's rear at t = 0 [m]
END_MARGIN = 200.0  # road kept beyond the leader's farthest position [m]
CUT_IN_ID = "cutin"  # SUMO id of the cut-in vehicle


@dataclass(frozen=True)
class SumoOptions:
    """How to run a config in SUMO (none of this is in the config file yet).

    ``net``: a user's ``.net.xml`` (default: a straight road from ``netgenerate``, long
    enough for the scenario); ``route``: the edges the platoon drives, in order (default:
    the network's first edge); ``step_method``: SUMO's position update; ``driver``: who
    computes the followers' commands (:data:`DRIVERS`); ``traffic``: humans and a cut-in;
    ``workdir``: where the network and route files go (default: a temporary folder).
    """

    net: Path | None = None
    route: tuple[str, ...] | None = None
    step_method: Literal["ballistic", "euler"] = "ballistic"
    driver: str = "platoonlab"
    traffic: Traffic = field(default_factory=Traffic)
    workdir: Path | None = None


def simulate(config: Config, options: SumoOptions | None = None) -> SimulationResult:
    """Co-simulate ``config`` in SUMO; the same :class:`SimulationResult` as
    :func:`platoonlab.simulate` (``.to_frame()``, ``.summary()``, ``.plot()``)."""
    opts = options or SumoOptions()
    if opts.driver not in DRIVERS:
        raise SimulationError(f"unknown SUMO driver {opts.driver!r} (known: {', '.join(DRIVERS)})")
    structure, plan, profiles = build([config])
    if opts.workdir is not None:
        opts.workdir.mkdir(parents=True, exist_ok=True)
        return _run(config, opts, structure.law, structure.fb_law, plan, profiles[0], opts.workdir)
    with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
        return _run(config, opts, structure.law, structure.fb_law, plan, profiles[0], Path(tmp))


def road_needed(config: Config, plan: KernelPlan, profile: LeaderProfile) -> tuple[float, float]:
    """``(offset, length)`` [m]: where our p = 0 lies on the road and how long the road must
    be (the leader's distance with its profile and no lag, never reversing, plus margins)."""
    p0, v0 = plan.p_init[0], plan.v_init[0]
    offset = float(-p0.min() + config.vehicles[-1].length + REAR_MARGIN)
    v = np.maximum(v0[0] + np.cumsum(profile.u) * plan.dt, 0.0)
    vmax = max((veh.max_speed or cc.TOP_SPEED) for veh in config.vehicles)
    travel = float(np.sum(np.minimum(v, vmax)) * plan.dt)
    return offset, offset + float(p0[0]) + travel + END_MARGIN


def _network(opts: SumoOptions, workdir: Path, length: float) -> Network:
    lanes = opts.traffic.lanes
    if opts.net is None:
        return straight_road(workdir, length, lanes)
    net = load_network(opts.net, opts.route)
    if net.length < length:
        raise SimulationError(
            f"{opts.net}: the route is {net.length:.0f} m long, the scenario needs {length:.0f} m"
        )
    if net.lanes < lanes:
        raise SimulationError(f"{opts.net}: traffic beside the platoon needs {lanes} lanes")
    return net


def _run(
    config: Config,
    opts: SumoOptions,
    law: Any,
    fb_law: Any,
    plan: KernelPlan,
    profile: LeaderProfile,
    workdir: Path,
) -> SimulationResult:
    n, dt, steps = config.n, plan.dt, plan.n_steps
    offset, length = road_needed(config, plan, profile)
    net = _network(opts, workdir, length)
    driver = DRIVERS[opts.driver](config)
    vtypes = [
        cc.vtype(f"platoon{i}", veh, net.lanes, driver.vtype_extra(i))
        for i, veh in enumerate(config.vehicles)
    ]
    if opts.traffic.lanes > 1:
        vtypes.append(human_vtype(opts.traffic.humans, opts.traffic.cut_in))
    routes = write_routes(workdir / "platoon.rou.xml", vtypes, net.route)
    args = [
        "--net-file", str(net.file),
        "--route-files", str(routes),
        "--step-length", repr(dt),
        "--step-method.ballistic", "true" if opts.step_method == "ballistic" else "false",
        "--collision.action", "warn",
        "--collision.check-junctions", "false",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--error-log", str(workdir / "sumo-errors.log"),
        "--seed", str(config.comms.seed),
    ]  # fmt: skip
    ids = [f"v{i}" for i in range(n)]
    p0, v0 = plan.p_init[0], plan.v_init[0]
    rec = _Recorder(steps + 1, n)
    with session(args) as ls:
        for i, vid in enumerate(ids):
            ls.vehicle.add(
                vid, ROUTE_ID, typeID=f"platoon{i}", depart="now", departLane="0",
                departPos=repr(float(p0[i] + offset)), departSpeed=repr(float(v0[i])),
            )  # fmt: skip
        humans = _add_humans(ls, opts.traffic, float(p0[0] + offset))
        ls.simulationStep()  # insertion step: the vehicles appear at their initial state
        missing = [vid for vid in ids if vid not in set(ls.vehicle.getIDList())]
        if missing:
            raise SimulationError(f"SUMO could not insert {', '.join(missing)} on {net.route[0]}")
        for i, vid in enumerate(ids):
            cc.arm(ls, vid, config.vehicles[i], driver.plexe_controller(i))
        for hid in humans:
            ls.vehicle.setLaneChangeMode(hid, 0)
        driver.start(ls, ids)
        st = new_state(plan)
        done = _loop(ls, config, opts, law, fb_law, plan, st, driver, ids, p0, rec)
    return rec.result(config, done, dt, driver.u_lag)


def _loop(
    ls: ModuleType,
    config: Config,
    opts: SumoOptions,
    law: Any,
    fb_law: Any,
    plan: KernelPlan,
    st: ControlState,
    driver: Driver,
    ids: list[str],
    p0: F,
    rec: _Recorder,
) -> int:
    n, dt = config.n, plan.dt
    length = plan.length[0]
    p, v, a = np.zeros(n), np.zeros(n), np.zeros(n)
    gap, gap_rate = np.full(n, np.nan), np.zeros(n)
    stopped = np.zeros(n, dtype=np.bool_)
    cut_in = opts.traffic.cut_in
    cutting = False
    t0 = ls.simulation.getTime()
    pad = {
        vid: cc.sumo_length(veh) - veh.length for vid, veh in zip(ids, config.vehicles, strict=True)
    }
    tc = ls.constants
    index = {vid: i for i, vid in enumerate(ids)}
    for i, vid in enumerate(ids):  # one call per step instead of five per vehicle
        ls.vehicle.subscribe(vid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION))
        if i > 0:
            ls.vehicle.subscribeLeader(vid, RADAR_RANGE)
    for k in range(plan.n_steps + 1):
        got = ls.vehicle.getAllSubscriptionResults()
        for i, vid in enumerate(ids):
            state = got[vid]
            p[i] = p0[i] + state[tc.VAR_DISTANCE]
            v[i] = state[tc.VAR_SPEED]
            a[i] = state[tc.VAR_ACCELERATION]
            stopped[i] = v[i] <= 0.0
        for i in range(1, n):
            ahead = got[ids[i]].get(tc.VAR_LEADER)
            if ahead is not None and ahead[0]:
                # SUMO needs a length > 0: undo the padding of a platoon vehicle.
                gap[i] = ahead[1] + pad.get(ahead[0], 0.0)
                j = index.get(ahead[0])
                v_ahead = v[j] if j is not None else ls.vehicle.getSpeed(ahead[0])
                gap_rate[i] = v_ahead - v[i]
            else:  # nothing within range: the platoon predecessor by geometry
                gap[i] = p[i - 1] - p[i] - length[i - 1]
                gap_rate[i] = v[i - 1] - v[i]
        control_step(law, fb_law, plan, 0, k, p, v, a, stopped, gap, gap_rate, st)
        u = driver.commands(ls, ids, st.u_ll, t0 + k * dt)
        collided = rec.record(k, p, v, a, u, st, stopped, length, ls.simulation)
        if collided and config.sim.stop_on_collision:
            return k + 1
        if k == plan.n_steps:
            break
        driver.actuate(ls, ids, st.u_ll, v)
        if cut_in is not None and abs(k * dt - cut_in.at) < 0.5 * dt:
            _cut_in(ls, ids, cut_in, p, v, length)
            cutting = True
        ls.simulationStep()
        if cutting and CUT_IN_ID in ls.vehicle.getIDList():
            # SUMO inserts a vehicle during the next step; only then can it change lanes.
            ls.vehicle.setLaneChangeMode(CUT_IN_ID, 0)
            ls.vehicle.changeLane(CUT_IN_ID, 0, max(cut_in.duration, dt))  # type: ignore[union-attr]
            cutting = False
    return plan.n_steps + 1


def _add_humans(ls: ModuleType, traffic: Traffic, front: float) -> list[str]:
    h = traffic.humans
    if h is None:
        return []
    ids = []
    for m in range(h.vehicles):
        hid = f"human{m}"
        ls.vehicle.add(
            hid, ROUTE_ID, typeID="human", depart="now", departLane="1",
            departPos=repr(front + h.ahead + m * h.spacing), departSpeed=repr(h.speed),
        )  # fmt: skip
        ids.append(hid)
    return ids


def _cut_in(ls: ModuleType, ids: list[str], cut: Any, p: F, v: F, length: F) -> None:
    i = cut.ahead_of
    if not 1 <= i < len(ids):
        raise SimulationError(f"cut_in.ahead_of: must be a follower 1..{len(ids) - 1}, got {i}")
    lane_pos = ls.vehicle.getLanePosition(ids[i])
    front = lane_pos + 0.5 * (p[i - 1] - length[i - 1] - p[i]) + 0.5 * cut.length
    ls.vehicle.add(
        CUT_IN_ID, ROUTE_ID, typeID="human", depart="now", departLane="1",
        departPos=repr(float(front)), departSpeed=repr(float(v[i])),
    )  # fmt: skip


class _Recorder:
    """Trajectories step by step; the native engine's metrics from them at the end."""

    def __init__(self, samples: int, n: int) -> None:
        shape = (samples, n)
        self.p, self.v, self.a, self.u = (np.full(shape, np.nan) for _ in range(4))
        self.mode = np.zeros(shape, dtype=np.int8)
        self.sumo_collisions: list[dict[str, Any]] = []

    def record(
        self,
        k: int,
        p: F,
        v: F,
        a: F,
        u: F,
        st: ControlState,
        stopped: Any,
        length: F,
        simulation: Any,
    ) -> bool:
        """Store step ``k``; true if a platoon gap is <= 0."""
        self.p[k], self.v[k], self.a[k], self.u[k] = p, v, a, u
        mode = self.mode[k]
        for i in range(1, mode.shape[0]):
            mode[i] = FALLBACK if st.fallback[i] else STOPPED if stopped[i] else CACC
        mode[0] = LEADER
        for c in simulation.getCollisions():
            self.sumo_collisions.append(
                {"t": k * simulation.getDeltaT(), "vehicle": c.collider, "other": c.victim,
                 "type": c.type}
            )  # fmt: skip
        return bool(np.any(p[:-1] - p[1:] - length[:-1] <= 0.0))

    def metrics(self, samples: int, gap: F, err: F, dt: float) -> F:
        """The accumulators of :data:`platoonlab.sim.kernel.METRICS` per vehicle, as the
        native kernel defines them (spacing-error metrics 0 and min gap inf for the leader)."""
        a, mode = self.a[:samples], self.mode[:samples]
        met = np.zeros((a.shape[1], len(METRICS)))
        col = METRICS.index
        met[:, col("max_abs_accel")] = np.max(np.abs(a), axis=0)
        if samples > 1:
            met[:, col("max_abs_jerk")] = np.max(np.abs(np.diff(a, axis=0)), axis=0) / dt
        fb = mode == FALLBACK
        met[:, col("fallback_time")] = fb.sum(axis=0) * dt
        met[:, col("fallback_episodes")] = (
            np.diff(fb.astype(np.int8), axis=0, prepend=0) == 1
        ).sum(axis=0)
        met[0, col("min_gap")] = np.inf
        met[1:, col("max_abs_spacing_error")] = np.max(np.abs(err[:, 1:]), axis=0)
        met[1:, col("sum_sq_spacing_error")] = np.sum(err[:, 1:] ** 2, axis=0)
        met[1:, col("min_gap")] = np.min(gap[:, 1:], axis=0)
        return met

    def result(self, config: Config, samples: int, dt: float, u_lag: int) -> SimulationResult:
        """The :class:`SimulationResult`; followers' commands read ``u_lag`` steps late
        are moved back onto their step."""
        t = np.arange(samples, dtype=np.float64) * dt
        if u_lag:
            self.u[: samples - u_lag, 1:] = self.u[u_lag:samples, 1:]
        p, v = self.p[:samples], self.v[:samples]
        length = np.array([veh.length for veh in config.vehicles])
        h = np.array([veh.headway for veh in config.vehicles])
        d = np.array([veh.standstill for veh in config.vehicles])
        gap = np.full_like(p, np.nan)
        gap[:, 1:] = p[:, :-1] - p[:, 1:] - length[:-1]
        err = gap - (h * v + d)
        mode = self.mode[:samples]
        collisions = mx.collisions(t, gap)
        platoon = {f"v{e['vehicle']}" for e in collisions}
        collisions += [c for c in self.sumo_collisions if c["vehicle"] not in platoon]
        return SimulationResult(
            config=config,
            t=t,
            p=p,
            v=v,
            a=self.a[:samples],
            u=self.u[:samples],
            gap=gap,
            spacing_error=err,
            mode=mode,
            collisions=collisions,
            fallback=mx.fallback_episodes(t, mode),
            stopped_early=samples < self.p.shape[0],
            vehicle_metrics=mx.vehicle_metrics(self.metrics(samples, gap, err, dt), samples, dt),
        )


# --------------------------------------------------------------------------- drivers
class Driver:
    """Who computes the followers' commands; the leader always follows its profile."""

    name = "platoonlab"
    u_lag = 0  # steps by which commands() reports the followers' commands late

    def __init__(self, config: Config) -> None:
        self.config = config
        self._held: set[str] = set()

    def vtype_extra(self, i: int) -> dict[str, float]:  # noqa: ARG002
        """Extra CC attributes of vehicle ``i``'s vType."""
        return {}

    def plexe_controller(self, i: int) -> str:  # noqa: ARG002
        """The Plexe controller active in vehicle ``i`` (overridden by a fixed acceleration)."""
        return "acc"

    def start(self, ls: ModuleType, ids: list[str]) -> None:
        """Once, after insertion."""

    def commands(self, ls: ModuleType, ids: list[str], u: F, time: float) -> F:  # noqa: ARG002
        """The commands of step k as recorded [m/s^2]."""
        return u.copy()

    def actuate(self, ls: ModuleType, ids: list[str], u: F, v: F) -> None:
        """Hand the commands to SUMO before it advances (``v`` the speeds [m/s])."""
        for i, vid in enumerate(ids):
            self.hold(ls, vid, float(u[i]), float(v[i]))

    def hold(self, ls: ModuleType, vid: str, u: float, v: float) -> None:
        """Command ``u`` [m/s^2] to ``vid``; a vehicle at rest commanded ``u <= 0`` is held
        at rest (SUMO's CC model would otherwise creep off at 0.1 m/s^2, as it turns the
        standstill into a minimal forward speed), like the native no-reverse rule."""
        if v <= 0.0 and u <= 0.0:
            ls.vehicle.setSpeed(vid, 0.0)
            self._held.add(vid)
            return
        if vid in self._held:
            ls.vehicle.setSpeed(vid, -1.0)  # back to the car-following model
            self._held.discard(vid)
        cc.set_fixed_acceleration(ls, vid, u)


class PlexeDriver(Driver):
    """Plexe's PLOEG or ACC inside SUMO's CC model computes every follower's command, with
    our controller's gains (``ploeg``: ``kp, kd``, h = the vehicle's headway; ``acc``:
    λ = kp h and 1/h = kv, Plexe's form ``-(1/h)(v - v_{i-1} + λ(h v + 2 - gap))``). Plexe's
    laws hard-code a standstill gap of 2 m, so the config must use ``spacing.standstill = 2``.
    PLOEG gets its predecessor's speed, acceleration and command every step (no delay)."""

    name = "plexe"
    u_lag = 1  # Plexe reports the command of the previous step

    def __init__(self, config: Config) -> None:
        super().__init__(config)
        kind = config.controller_cls.kind
        if kind not in ("ploeg", "acc"):
            raise SimulationError(
                f"controller.kind: the plexe driver runs 'ploeg' or 'acc', got {kind!r}"
            )
        self.kind = kind
        for veh in config.vehicles[1:]:
            if abs(veh.standstill - cc.PLEXE_STANDSTILL) > 1e-12:
                raise SimulationError(
                    f"spacing.standstill: Plexe's {kind} uses {cc.PLEXE_STANDSTILL:g} m,"
                    f" got {veh.standstill:g} (vehicle {veh.index})"
                )
            if kind == "acc":
                g = veh.gains
                h = g.headway if g.headway is not None else veh.headway  # type: ignore[attr-defined]
                if h <= 0 or abs(g.kv * h - 1.0) > 1e-9:  # type: ignore[attr-defined]
                    raise SimulationError(
                        f"controller.kv: Plexe's ACC has kv = 1/h = {1 / h if h else math.inf:g},"
                        f" got {g.kv:g} (vehicle {veh.index})"  # type: ignore[attr-defined]
                    )

    def _headway(self, i: int) -> float:
        veh = self.config.vehicles[i]
        h = getattr(veh.gains, "headway", None)
        return float(veh.headway if h is None else h)

    def vtype_extra(self, i: int) -> dict[str, float]:
        veh = self.config.vehicles[i]
        if self.kind == "acc":
            return {"lambda": float(veh.gains.kp) * self._headway(i)}  # type: ignore[attr-defined]
        return {
            "ploegH": veh.headway,
            "ploegKp": float(veh.gains.kp),  # type: ignore[attr-defined]
            "ploegKd": float(veh.gains.kd),  # type: ignore[attr-defined]
        }

    def plexe_controller(self, i: int) -> str:
        return "acc" if i == 0 else self.kind

    def start(self, ls: ModuleType, ids: list[str]) -> None:
        for i, vid in enumerate(ids[1:], start=1):
            if self.kind == "acc":
                cc.set_param(ls, vid, cc.ACC_HEADWAY, self._headway(i))
            else:
                cc.set_param(ls, vid, cc.USE_CONTROLLER_ACCELERATION, 1)

    def commands(self, ls: ModuleType, ids: list[str], u: F, time: float) -> F:
        out = u.copy()
        for i, vid in enumerate(ids[1:], start=1):
            out[i] = cc.get_param(ls, vid, cc.SPEED_AND_ACCELERATION)[2]
            if self.kind == "ploeg":
                cc.feed_preceding(ls, vid, ids[i - 1], time)
        return out

    def actuate(self, ls: ModuleType, ids: list[str], u: F, v: F) -> None:
        self.hold(ls, ids[0], float(u[0]), float(v[0]))


DRIVERS: dict[str, Callable[[Config], Driver]] = {"platoonlab": Driver, "plexe": PlexeDriver}
"""Registry of drivers by name (:attr:`SumoOptions.driver`)."""


def check_installed() -> None:
    """Raise :class:`SimulationError` (one line) if SUMO is missing."""
    libsumo()
