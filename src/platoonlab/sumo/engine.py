"""Co-simulation: our controllers, channels and sensors; SUMO moves the vehicles.

Per step ``k`` (``t_k = k dt``, SUMO's step length ``dt``):

1. read every platoon vehicle's state from SUMO: position of the front bumper
   ``p = p_0 + odometer`` [m], speed [m/s], acceleration [m/s^2], and its range sensor
   (SUMO's nearest vehicle ahead on the lane, gap bumper to bumper and its rate);
2. :func:`platoonlab.step.pipeline.control_step` computes the commands (leader profile,
   channels, sensors, laws, low-level loop) exactly as the native engine does; the range
   sensor is SUMO's (which may see an intruder, see :mod:`platoonlab.sumo.traffic`) and the
   ``u`` stored for the channels is the command sent, not the one SUMO's engine model
   finally applied;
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

Who computes the followers' commands is a driver of :mod:`platoonlab.sumo.drivers`
(``platoonlab``: our laws; ``plexe``: Plexe's PLOEG or ACC inside CC); human traffic and
the scripted ``[sumo.cut_in]`` are in :mod:`platoonlab.sumo.traffic`, the record in
:mod:`platoonlab.sumo.record`.

``[[maneuvers]]`` (join, leave, cut-in; driver ``platoonlab`` only): the road has two
lanes, a joiner departs on lane 1 (:mod:`platoonlab.maneuver.plan`'s initial state), and at
step 1 the ranges are lane aware, from SUMO's leaders (:mod:`platoonlab.sumo.scene`); before
step 2 every slot's agent runs at the controller ticks and sets the step's slot weights,
extra gaps, link mask, override and trust in the predecessor's acceleration
(:mod:`platoonlab.sumo.agents`); before SUMO advances, a vehicle whose agent is on another
lane is changed there by SUMO, and a cut-in's intruder, a SUMO vehicle, follows its script
and SUMO's lane changes (:mod:`platoonlab.sumo.intruder`). The result has the native
maneuver engine's fields (:mod:`platoonlab.sumo.lanerecord`). ``[sumo.cut_in]`` stays what
it was, a driver that changes into the lane without any protocol (it may be combined with
maneuvers; the platoon then detects it as any foreign vehicle only if a cut-in names its
follower).
"""

from __future__ import annotations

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
from platoonlab.maneuver.plan import ManeuverPlan, build_plan
from platoonlab.scenario import LeaderProfile
from platoonlab.sim.kernel import KernelPlan
from platoonlab.sim.plan import build
from platoonlab.sim.result import SimulationResult
from platoonlab.step.laws import LawAddress
from platoonlab.step.pipeline import StepState, compiled_step, fresh_state
from platoonlab.sumo import cc
from platoonlab.sumo.agents import Agents
from platoonlab.sumo.backend import session
from platoonlab.sumo.drivers import DRIVERS, Driver
from platoonlab.sumo.lanerecord import LaneRecorder
from platoonlab.sumo.network import Network, load_network, straight_road
from platoonlab.sumo.record import Recorder
from platoonlab.sumo.routes import ROUTE_ID, write_routes
from platoonlab.sumo.scene import Scene
from platoonlab.sumo.traffic import (
    Traffic,
    add_cut_in,
    add_humans,
    change_lane,
    check_traffic,
    human_vtype,
)

F = npt.NDArray[np.float64]

RADAR_RANGE = 1000.0  # lookahead of the range sensor [m]
REAR_MARGIN = 10.0  # road before the last vehicle's rear at t = 0 [m]
END_MARGIN = 200.0  # road kept beyond the leader's farthest position [m]
PROGRESS_EVERY = 100  # steps between progress callbacks


@dataclass(frozen=True)
class SumoOptions:
    """How to run a config in SUMO (none of this is in the config file yet).

    ``net``: a user's ``.net.xml`` (default: a straight road from ``netgenerate``, long
    enough for the scenario); ``route``: the edges the platoon drives, in order (default:
    the network's first edge); ``step_method``: SUMO's position update; ``driver``: who
    computes the followers' commands (:data:`DRIVERS`); ``traffic``: humans and a cut-in;
    ``workdir``: where the network and route files go (default: a temporary folder);
    ``progress``: called as ``progress(k, steps)`` every :data:`PROGRESS_EVERY` steps (for
    a progress bar; co-simulating the paper's 60 s takes about a second).
    """

    net: Path | None = None
    route: tuple[str, ...] | None = None
    step_method: Literal["ballistic", "euler"] = "ballistic"
    driver: str = "platoonlab"
    traffic: Traffic = field(default_factory=Traffic)
    workdir: Path | None = None
    progress: Callable[[int, int], None] | None = field(default=None, compare=False)


def simulate(config: Config, options: SumoOptions | None = None) -> SimulationResult:
    """Co-simulate ``config`` in SUMO; the same :class:`SimulationResult` as
    :func:`platoonlab.simulate` (``.to_frame()``, ``.summary()``, ``.plot()``)."""
    opts = options or SumoOptions()
    if opts.driver not in DRIVERS:
        raise SimulationError(f"unknown SUMO driver {opts.driver!r} (known: {', '.join(DRIVERS)})")
    mplan = build_plan(config) if config.maneuvers else None
    if mplan is not None and opts.driver != "platoonlab":
        raise SimulationError(
            f"sumo.driver = {opts.driver!r} cannot run [[maneuvers]] (Plexe's controllers"
            " ignore the slot weights, links and overrides); use driver = 'platoonlab'"
        )
    structure, plan, profiles = build([config])
    law, fb_law, profile = structure.law, structure.fb_law, profiles[0]
    if opts.workdir is not None:
        opts.workdir.mkdir(parents=True, exist_ok=True)
        return _run(config, opts, law, fb_law, plan, profile, opts.workdir, mplan)
    with tempfile.TemporaryDirectory(prefix="platoonlab-sumo-") as tmp:
        return _run(config, opts, law, fb_law, plan, profile, Path(tmp), mplan)


def platoon_ids(n: int) -> list[str]:
    """The SUMO ids of the platoon's ``n`` vehicles (``v0`` the leader)."""
    return [f"v{i}" for i in range(n)]


def road_needed(config: Config, plan: KernelPlan, profile: LeaderProfile) -> tuple[float, float]:
    """``(offset, length)`` [m]: where our p = 0 lies on the road and how long the road must
    be (the leader's distance with its profile and no lag, never reversing, plus margins)."""
    p0, v0 = plan.p_init[0], plan.v_init[0]
    offset = float(-p0.min() + config.vehicles[-1].length + REAR_MARGIN)
    v = np.maximum(v0[0] + np.cumsum(profile.u) * plan.dt, 0.0)
    vmax = max((veh.max_speed or cc.TOP_SPEED) for veh in config.vehicles)
    travel = float(np.sum(np.minimum(v, vmax)) * plan.dt)
    return offset, offset + float(p0[0]) + travel + END_MARGIN


def _network(opts: SumoOptions, workdir: Path, length: float, lanes: int) -> Network:
    if opts.net is None:
        return straight_road(workdir, length, lanes)
    net = load_network(opts.net, opts.route)
    if net.length < length:
        raise SimulationError(
            f"{opts.net}: the route is {net.length:.0f} m long, the scenario needs {length:.0f} m"
        )
    if net.lanes < lanes:
        raise SimulationError(
            f"{opts.net}: traffic or maneuvers beside the platoon need {lanes} lanes"
        )
    return net


def _run(
    config: Config,
    opts: SumoOptions,
    law: Any,
    fb_law: Any,
    plan: KernelPlan,
    profile: LeaderProfile,
    workdir: Path,
    mplan: ManeuverPlan | None,
) -> SimulationResult:
    n, dt, steps = config.n, plan.dt, plan.n_steps
    ids = platoon_ids(n)
    scene = agents = None
    if mplan is not None:
        joiners = [m.vehicle for m in mplan.maneuvers if m.kind == "join"]
        scene = Scene(ids, mplan.lanes0, mplan.traffic, config.vehicles, joiners)
        agents = Agents(mplan, plan)
    check_traffic(opts.traffic, n, config.sim.duration)
    offset, length = road_needed(config, plan, profile)
    lanes = max(opts.traffic.lanes, 1 if scene is None else 2)
    net = _network(opts, workdir, length, lanes)
    driver = DRIVERS[opts.driver](config)
    vtypes = [
        cc.vtype(f"platoon{i}", veh, net.lanes, driver.vtype_extra(i))
        for i, veh in enumerate(config.vehicles)
    ]
    if opts.traffic.lanes > 1:
        vtypes.append(human_vtype(opts.traffic.humans, opts.traffic.cut_in))
    if scene is not None:
        vtypes.extend(scene.vtypes())
    routes = write_routes(workdir / "platoon.rou.xml", vtypes, net.route)
    args = [
        "--net-file", str(net.file),
        "--route-files", str(routes),
        "--step-length", repr(dt),
        "--step-method.ballistic", "true" if opts.step_method == "ballistic" else "false",
        "--collision.action", "warn",
        "--collision.check-junctions", "false",
        "--time-to-teleport", "-1",
        "--no-step-log", "true",
        "--no-warnings", "true",
        "--error-log", str(workdir / "sumo-errors.log"),
        "--seed", str(config.comms.seed),
    ]  # fmt: skip
    p0, v0 = plan.p_init[0], plan.v_init[0]
    rec = Recorder(steps + 1, ids) if scene is None else LaneRecorder(steps + 1, ids, scene)
    lane0 = scene.lanes if scene is not None else np.zeros(n, dtype=np.int64)
    with session(args) as ls:
        for i, vid in enumerate(ids):
            ls.vehicle.add(
                vid, ROUTE_ID, typeID=f"platoon{i}", depart="now", departLane=str(lane0[i]),
                departPos=repr(float(p0[i] + offset)), departSpeed=repr(float(v0[i])),
            )  # fmt: skip
        humans = add_humans(ls, opts.traffic, float(p0[0] + offset))
        ls.simulationStep()  # insertion step: the vehicles appear at their initial state
        missing = [vid for vid in ids if vid not in set(ls.vehicle.getIDList())]
        if missing:
            raise SimulationError(f"SUMO could not insert {', '.join(missing)} on {net.route[0]}")
        for i, vid in enumerate(ids):
            cc.arm(ls, vid, config.vehicles[i], driver.plexe_controller(i))
        for hid in humans:
            ls.vehicle.setLaneChangeMode(hid, 0)
        driver.start(ls, ids)
        st: StepState = fresh_state(plan, 0)
        done = _loop(ls, config, opts, law, fb_law, plan, st, driver, ids, p0, rec, scene, agents)
    if isinstance(rec, LaneRecorder) and agents is not None:
        return rec.maneuver_result(config, done, dt, driver.u_lag, agents, bool(plan.safety))
    return rec.result(config, done, dt, driver.u_lag)


def _loop(
    ls: ModuleType,
    config: Config,
    opts: SumoOptions,
    law: Any,
    fb_law: Any,
    plan: KernelPlan,
    st: StepState,
    driver: Driver,
    ids: list[str],
    p0: F,
    rec: Recorder,
    scene: Scene | None,
    agents: Agents | None,
) -> int:
    n, dt = config.n, plan.dt
    length = plan.length[0]
    p, v, a = np.zeros(n), np.zeros(n), np.zeros(n)
    gap, gap_rate = np.full(n, np.nan), np.zeros(n)
    stopped = np.zeros(n, dtype=np.bool_)
    cut_in = opts.traffic.cut_in
    cutting = False
    step = compiled_step(plan, st)
    law, fb_law = LawAddress(law), LawAddress(fb_law)
    t0 = ls.simulation.getTime()
    pad = {
        vid: cc.sumo_length(veh) - veh.length for vid, veh in zip(ids, config.vehicles, strict=True)
    }
    tc = ls.constants
    if scene is None:
        _subscribe(ls, ids)
    else:
        scene.subscribe(ls)
    for k in range(plan.n_steps + 1):
        if opts.progress is not None and k % PROGRESS_EVERY == 0:
            opts.progress(k, plan.n_steps)
        got = ls.vehicle.getAllSubscriptionResults()
        for i, vid in enumerate(ids):
            state = got.get(vid)
            if state is None:
                raise SimulationError(
                    f"vehicle {i} left the SUMO network at t = {k * dt:.2f} s"
                    " (the end of its route)"
                )
            p[i] = p0[i] + state[tc.VAR_DISTANCE]
            v[i] = state[tc.VAR_SPEED]
            a[i] = state[tc.VAR_ACCELERATION]
            stopped[i] = v[i] <= 0.0
        if scene is None:
            _sense(ls, got, ids, p, v, length, pad, gap, gap_rate)
        else:
            scene.read(ls, k, dt, got)
            scene.sense(ls, got, p, v, length, pad, gap, gap_rate)
        if agents is not None:
            agents.before_step(k, p, gap, st)
        step(law, fb_law, plan, 0, k, k % plan.ring, p, v, a, stopped, gap, gap_rate, st)
        u = driver.commands(ls, ids, st.u_ll, t0 + k * dt)
        collided = rec.record(k, p, v, a, u, st, stopped, length, ls.simulation)
        if collided and config.sim.stop_on_collision:
            return k + 1
        if k == plan.n_steps:
            break
        driver.actuate(ls, ids, st.u_ll, v)
        if scene is not None and agents is not None:
            scene.steer(ls, k, dt, agents.lanes, (p, v, a, length), driver.hold)
        if cut_in is not None and abs(k * dt - cut_in.at) < 0.5 * dt:
            add_cut_in(ls, ids, cut_in, p, v, length)
            cutting = True
        ls.simulationStep()
        if cutting and cut_in is not None:
            # SUMO inserts a vehicle during the next step; only then can it change lanes.
            cutting = not change_lane(ls, cut_in, dt)
    return plan.n_steps + 1


def _subscribe(ls: ModuleType, ids: list[str]) -> None:
    """Without maneuvers: state of every vehicle, leader of every follower (one call per
    step instead of five per vehicle)."""
    tc = ls.constants
    for i, vid in enumerate(ids):
        ls.vehicle.subscribe(vid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION))
        if i > 0:
            ls.vehicle.subscribeLeader(vid, RADAR_RANGE)


def _sense(
    ls: ModuleType,
    got: dict[str, Any],
    ids: list[str],
    p: F,
    v: F,
    length: F,
    pad: dict[str, float],
    gap: F,
    gap_rate: F,
) -> None:
    """Without maneuvers: each follower's range is SUMO's leader (an intruder of
    ``[sumo.cut_in]``, a platoon vehicle), else its predecessor by geometry."""
    tc = ls.constants
    index = {vid: i for i, vid in enumerate(ids)}
    for i in range(1, len(ids)):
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
