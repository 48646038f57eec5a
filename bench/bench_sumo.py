"""Vehicle-steps per second: SUMO's CC model (Plexe's PLOEG, via libsumo) against our engine.

Same platoon and step for every peer: 10 vehicles, dt = 0.01 s, 60 s. Ours: the paper's
linear MPF law (r = 2) with Δ = 0.05 s and 10% Bernoulli loss, single run
(``platoonlab.simulate``) and batch (``platoonlab.sim.engine.run_batch``); SUMO: the same
platoon on a straight road, every follower running Plexe's PLOEG inside the CC model
with auto-feeding (SUMO reads the predecessor's data itself, no Python per vehicle), the
leader's profile set only when it changes value (SUMO's own loop otherwise). Also our
co-simulation (our laws, SUMO moving the vehicles). Printed as ratios measured in the
same run. Run: ``python bench/bench_sumo.py``.

Where the co-simulation's time goes is printed next (one profiled run, grouped: SUMO's
step, libsumo setters, libsumo getters, our compiled step, the rest in Python), with the
*floor*: the same platoon stepped by SUMO with the cheapest per-vehicle command call
(``setParameter`` of CC's fixed acceleration) and the one subscription read per step that
any co-simulation needs, and nothing else. The co-simulation cannot be faster than that
floor while it commands each vehicle by one libsumo call per step.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

VEHICLES = 10
DT = 0.01  # [s]
DURATION = 60.0  # [s]
BATCH = 256  # runs: four full lockstep blocks of 64


def platoon_doc() -> dict[str, Any]:
    return {
        "platoon": {"vehicles": VEHICLES, "topology": "mpf", "predecessors": 2},
        "vehicle": {"tau": 0.9, "length": 4.0},
        "spacing": {"headway": 0.78, "standstill": 2.0},
        "controller": {"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41},
        "comms": {"delay": 0.05, "loss": 0.1},
        "leader": {
            "segments": [
                {"kind": "step", "start": 5.0, "end": 15.0, "value": 0.1},
                {"kind": "half-sine", "start": 20.0, "amplitude": -0.25, "omega": 1.0},
            ]
        },
        "sim": {"duration": DURATION, "dt": DT, "initial": {"speeds": [20.0] * VEHICLES}},
    }


def best_of(fn: Any, repeat: int = 3) -> float:
    """Shortest wall time of ``repeat`` calls [s]."""
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def sumo_cc(config: Any, workdir: Path) -> float:
    """Wall time [s] of the platoon in SUMO with Plexe's PLOEG in every follower."""
    from platoonlab.scenario import leader_profile
    from platoonlab.sim.plan import initial_state
    from platoonlab.sumo import cc
    from platoonlab.sumo.backend import session
    from platoonlab.sumo.network import straight_road
    from platoonlab.sumo.routes import ROUTE_ID, write_routes

    net = straight_road(workdir, 3000.0)
    extra = {"ploegH": 0.78, "ploegKp": 0.2, "ploegKd": 0.7}
    vtypes = [cc.vtype(f"t{i}", v, 1, extra) for i, v in enumerate(config.vehicles)]
    routes = write_routes(workdir / "b.rou.xml", vtypes, net.route)
    p0, v0 = initial_state(config)
    u0 = leader_profile(config).u
    args = ["-n", str(net.file), "-r", str(routes), "--step-length", str(DT),
            "--step-method.ballistic", "true", "--no-step-log", "true",
            "--no-warnings", "true", "--error-log", str(workdir / "e.log")]  # fmt: skip
    ids = [f"v{i}" for i in range(VEHICLES)]
    with session(args) as ls:
        for i, vid in enumerate(ids):
            ls.vehicle.add(vid, ROUTE_ID, typeID=f"t{i}", departPos=str(p0[i] + 200.0),
                           departSpeed=str(v0[i]))  # fmt: skip
        ls.simulationStep()
        for i, vid in enumerate(ids):
            cc.arm(ls, vid, config.vehicles[i], "acc" if i == 0 else "ploeg")
            if i > 0:
                cc.set_param(ls, vid, "ccaf", 1, ids[0], ids[i - 1])
                cc.set_param(ls, vid, cc.USE_CONTROLLER_ACCELERATION, 1)
        t0 = time.perf_counter()
        for k in range(round(DURATION / DT)):
            if k == 0 or u0[k] != u0[k - 1]:  # Python only when the profile changes
                cc.set_fixed_acceleration(ls, ids[0], float(u0[k]))
            ls.simulationStep()
        return time.perf_counter() - t0


def floor(config: Any, workdir: Path) -> float:
    """Wall time [s] of the platoon in SUMO with one CC fixed-acceleration ``setParameter``
    per vehicle per step and one ``getAllSubscriptionResults`` per step, no computation."""
    from platoonlab.sim.plan import initial_state
    from platoonlab.sumo import cc
    from platoonlab.sumo.backend import session
    from platoonlab.sumo.network import straight_road
    from platoonlab.sumo.routes import ROUTE_ID, write_routes

    net = straight_road(workdir, 3000.0)
    vtypes = [cc.vtype(f"t{i}", v, 1, {}) for i, v in enumerate(config.vehicles)]
    routes = write_routes(workdir / "f.rou.xml", vtypes, net.route)
    p0, v0 = initial_state(config)
    args = ["-n", str(net.file), "-r", str(routes), "--step-length", str(DT),
            "--step-method.ballistic", "true", "--no-step-log", "true",
            "--no-warnings", "true", "--error-log", str(workdir / "e.log")]  # fmt: skip
    ids = [f"v{i}" for i in range(VEHICLES)]
    with session(args) as ls:
        tc = ls.constants
        for i, vid in enumerate(ids):
            ls.vehicle.add(vid, ROUTE_ID, typeID=f"t{i}", departPos=str(p0[i] + 200.0),
                           departSpeed=str(v0[i]))  # fmt: skip
        ls.simulationStep()
        for i, vid in enumerate(ids):
            cc.arm(ls, vid, config.vehicles[i])
            ls.vehicle.subscribe(vid, (tc.VAR_DISTANCE, tc.VAR_SPEED, tc.VAR_ACCELERATION))
        t0 = time.perf_counter()
        for k in range(round(DURATION / DT)):
            ls.vehicle.getAllSubscriptionResults()
            u = 1e-3 * (k % 7)  # a new command every step
            for vid in ids:
                cc.set_fixed_acceleration(ls, vid, u)
            ls.simulationStep()
        return time.perf_counter() - t0


def breakdown(config: Any) -> dict[str, float]:
    """Seconds of one profiled co-simulation run by group (see the module docstring)."""
    import cProfile
    import pstats

    from platoonlab.sumo import simulate as cosim

    prof = cProfile.Profile()
    prof.runcall(cosim, config)
    stats = pstats.Stats(prof)
    groups = {"SUMO step": 0.0, "libsumo set": 0.0, "libsumo get": 0.0, "compiled step": 0.0}
    total = 0.0
    for (_file, _line, name), row in stats.stats.items():  # type: ignore[attr-defined]
        own = row[2]
        total += own
        if "simulation_step" in name:
            groups["SUMO step"] += own
        elif "_libsumo" in name and ("_set" in name or "subscribe" in name):
            groups["libsumo set"] += own
        elif "_libsumo" in name:
            groups["libsumo get"] += own
        elif "control_step" in name:
            groups["compiled step"] += own
    groups["Python (ours)"] = total - sum(groups.values())
    return groups


def _sumo_once(config: Any) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        return sumo_cc(config, Path(tmp))


def main() -> int:
    from platoonlab.errors import SimulationError

    try:
        import platoonlab.sumo  # raises without the extra
    except SimulationError:
        print("SUMO not installed (pip install 'platoonlab[sumo]'): nothing to compare")
        return 0
    import platoonlab
    from platoonlab.sim.engine import run_batch
    from platoonlab.sumo import simulate as cosim

    config = platoonlab.parse(platoon_doc())
    steps = round(DURATION / DT)
    vsteps = VEHICLES * steps
    platoonlab.simulate(config)  # compile
    single = best_of(lambda: platoonlab.simulate(config))
    run_batch([config] * 2, seeds=[0, 1])
    batch = best_of(lambda: run_batch([config] * BATCH, seeds=range(BATCH)), repeat=2)
    sumo = min(_sumo_once(config) for _ in range(2))
    cosim(config)  # compile the co-simulation's control step
    co = best_of(lambda: cosim(config), repeat=1)
    with tempfile.TemporaryDirectory() as tmp:
        low = floor(config, Path(tmp))

    rates = {
        "SUMO CC (Plexe PLOEG, libsumo)": vsteps / sumo,
        "platoonlab single run": vsteps / single,
        f"platoonlab batch ({BATCH} runs)": BATCH * vsteps / batch,
        "platoonlab co-simulation in SUMO": vsteps / co,
        "floor: SUMO + 1 setter/vehicle + 1 read": vsteps / low,
    }
    base = rates["SUMO CC (Plexe PLOEG, libsumo)"]
    print(f"{VEHICLES} vehicles, dt = {DT} s, {DURATION:g} s ({vsteps} vehicle-steps per run)")
    for name, rate in rates.items():
        print(f"  {name:<40} {rate:12.3e} vehicle-steps/s   x{rate / base:8.3g} SUMO CC")
    groups = breakdown(config)
    total = sum(groups.values())
    print("co-simulation, one profiled run:")
    for name, sec in groups.items():
        print(f"  {name:<16} {sec:7.3f} s  {100 * sec / total:5.1f} %")
    return 0


if __name__ == "__main__":
    sys.exit(main())
