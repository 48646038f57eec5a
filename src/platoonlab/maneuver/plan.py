"""A config's maneuvers as data: the phases, the union topology, the initial lanes and
positions, and the traffic (:class:`ManeuverPlan`).

Slots. The platoon's ``N`` vehicles are slots in their final order for the whole run; a
*phase* is a set ``S`` of present slots (in lane 0 and in the platoon). Its neighbour sets
are the config's topology rule applied to ``len(S)`` vehicles (MPF's ``r`` capped at
``len(S) - 1``), mapped back to the slot indices in ``S`` order; an ``explicit`` topology's
sets are restricted to ``S`` (a follower left without a neighbour ahead is refused).

The union. The engines' link tables are built once on the union of the links of every set
of present slots the maneuvers can reach (each join/leave done or not: at most ``2^k``
sets for ``k`` of them), so the links never change during a run: phases only switch links
on and off (``l_on``). A joiner listens to its predecessors of its "after" set while it
approaches, which that set's links already contain.

Initial state. Without ``[sim.initial] positions`` the present vehicles start at their
desired gaps as if the absent slots were not there (the platoon is closed over them), and
a joiner starts in lane 1 ``behind`` metres behind where its slot is (at its desired gap
behind the nearest present slot ahead). Speeds are ``[sim.initial] speeds``, a joiner its
slot's. With positions given, they are used as written.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping
from dataclasses import dataclass

from platoonlab import topology as topo
from platoonlab.config import Config
from platoonlab.config.maneuvers import ManeuverSection
from platoonlab.errors import ConfigError
from platoonlab.scenario import initial_state

RANGE_MAX = 150.0
"""[m] the range the engines pass to the laws when nothing is ahead (a radar's range; the
sensor model's range is +inf then)."""
DETECT_FLOOR = 1.0
"""[m] the smallest cut-in detection threshold (a range this much below the V2V gap)."""
DETECT_SIGMAS = 4.0
"""The detection threshold in gap-sensor standard deviations, when larger than the floor."""
MAX_SLOT_MANEUVERS = 8
"""At most this many joins and leaves in one config (the union covers 2^k slot sets)."""

Sets = tuple[tuple[int, ...], ...]
"""Neighbour sets by slot (``()`` for an absent slot and the leader)."""


@dataclass(frozen=True)
class Phase:
    """A stretch of the run with one set of present slots (for the record and ``analyze``)."""

    name: str  # "initial", "after maneuvers[0] (join 2)", ...
    present: tuple[int, ...]
    neighbors: Sets


@dataclass(frozen=True)
class Intruder:
    """The non-platoon vehicle of a cut-in (it never communicates)."""

    maneuver: int
    follower: int  # the slot it cuts in front of
    start: float  # [s] it begins its lane change (in lane 1 until start + lane_change)
    lane_change: float  # [s]
    accel: float  # [m/s^2] its command for ``brake`` s once in lane 0
    brake: float  # [s]
    stay: float | None  # [s] in lane 0 for this long, then back to lane 1; None: stays
    length: float  # [m]

    @property
    def enter(self) -> float:
        """When it is in lane 0 [s]."""
        return self.start + self.lane_change

    @property
    def exit(self) -> float | None:
        """When it is back in lane 1 [s] (None: never)."""
        if self.stay is None:
            return None
        return self.enter + self.stay + self.lane_change


@dataclass(frozen=True)
class ManeuverPlan:
    """What every engine and agent needs to know about a config's maneuvers."""

    n: int
    maneuvers: tuple[ManeuverSection, ...]
    headway: tuple[float, ...]  # [s] by slot
    standstill: tuple[float, ...]  # [m]
    length: tuple[float, ...]  # [m]
    delay: float  # [s] the comms delay Δ messages are delivered after
    threshold: float  # [m] the cut-in detection threshold
    sets: Mapping[frozenset[int], Sets]  # the neighbour sets of every reachable slot set
    phases: tuple[Phase, ...]
    union: topo.Topology
    present0: tuple[bool, ...]  # in the platoon at t = 0
    lanes0: tuple[int, ...]
    p_init: tuple[float, ...]  # [m]
    v_init: tuple[float, ...]  # [m/s]
    traffic: tuple[Intruder, ...]

    def neighbors(self, present: frozenset[int]) -> Sets:
        """The neighbour sets of the present slots ``present``."""
        return self.sets[present]

    def maneuver_of(self, slot: int) -> int | None:
        """The maneuver (index) naming ``slot``, if any."""
        for k, man in enumerate(self.maneuvers):
            if man.vehicle == slot:
                return k
        return None

    @property
    def cut_ins(self) -> tuple[int, ...]:
        """The followers some cut-in targets."""
        return tuple(m.vehicle for m in self.maneuvers if m.kind == "cut_in")


def phase_sets(config: Config, present: tuple[int, ...], where: str) -> Sets:
    """The neighbour sets by slot for the present slots ``present`` (sorted, leader first):
    the topology rule on ``len(present)`` vehicles mapped back to slots, or an explicit
    topology restricted to them (``where`` names the phase in errors)."""
    n = config.n
    out: list[tuple[int, ...]] = [() for _ in range(n)]
    if len(present) < 2:
        return tuple(out)
    raw = config.raw.platoon
    if raw.neighbors is not None:
        pos = set(present)
        for s in present[1:]:
            kept = tuple(j for j in config.topology.neighbors[s] if j in pos)
            if not any(j < s for j in kept):
                raise ConfigError(
                    f"{where}: slot {s} has no neighbour ahead left in platoon.neighbors"
                )
            out[s] = kept
        return tuple(out)
    assert raw.topology is not None  # a named topology when no explicit sets
    r = raw.predecessors
    if r is not None:
        r = min(r, len(present) - 1)
    local = topo.make(raw.topology, len(present), r, config.base_dir)
    for k, s in enumerate(present):
        out[s] = tuple(present[j] for j in local.neighbors[k])
    return tuple(out)


def _label(k: int, man: ManeuverSection) -> str:
    return f"maneuvers[{k}] ({man.kind} {man.vehicle})"


def build_plan(config: Config) -> ManeuverPlan:
    """The :class:`ManeuverPlan` of ``config`` (which has ``[[maneuvers]]``)."""
    n = config.n
    mans = config.maneuvers
    slot_mans = [(k, m) for k, m in enumerate(mans) if m.changes_slots]
    if len(slot_mans) > MAX_SLOT_MANEUVERS:
        raise ConfigError(
            f"maneuvers: at most {MAX_SLOT_MANEUVERS} joins and leaves, got {len(slot_mans)}"
        )
    joiners = {m.vehicle for m in mans if m.kind == "join"}
    base = frozenset(range(n)) - joiners
    sets: dict[frozenset[int], Sets] = {}
    for done in itertools.product((False, True), repeat=len(slot_mans)):
        present = set(base)
        names = []
        for flag, (k, man) in zip(done, slot_mans, strict=True):
            if not flag:
                continue
            names.append(_label(k, man))
            if man.kind == "join":
                present.add(man.vehicle)
            else:
                present.discard(man.vehicle)
        key = frozenset(present)
        where = "maneuvers: the phase " + (" + ".join(names) if names else "initial")
        sets[key] = phase_sets(config, tuple(sorted(key)), where)
    phases = [Phase("initial", tuple(sorted(base)), sets[base])]
    present = set(base)
    for k, man in sorted(slot_mans, key=lambda km: km[1].start):
        if man.kind == "join":
            present.add(man.vehicle)
        else:
            present.discard(man.vehicle)
        key = frozenset(present)
        phases.append(Phase(f"after {_label(k, man)}", tuple(sorted(key)), sets[key]))
    union_sets: list[set[int]] = [set() for _ in range(n)]
    for nbrs in sets.values():
        for i, row in enumerate(nbrs):
            union_sets[i].update(row)
    union = topo.Topology(
        name=f"union of {config.topology.name} phases",
        neighbors=tuple(tuple(sorted(s)) for s in union_sets),
    )
    for k, man in enumerate(mans):
        if man.kind != "cut_in":
            continue
        f = man.vehicle
        for key, nbrs in sets.items():
            ahead = max(j for j in key if j < f) if f in key else None
            if ahead is not None and ahead not in nbrs[f]:
                raise ConfigError(
                    f"maneuvers[{k}].vehicle: slot {f} does not hear slot {ahead} ahead of it"
                    " in every phase (a cut-in is detected against its V2V gap)"
                )
    p, v = _initial(config, base)
    sensors = config.sensors
    threshold = max(DETECT_FLOOR, DETECT_SIGMAS * float(sensors.gap_noise))
    traffic = tuple(
        Intruder(
            maneuver=k,
            follower=m.vehicle,
            start=m.start,
            lane_change=m.lane_change,
            accel=m.accel,
            brake=m.brake,
            stay=m.stay,
            length=m.length,
        )
        for k, m in enumerate(mans)
        if m.kind == "cut_in"
    )
    return ManeuverPlan(
        n=n,
        maneuvers=mans,
        headway=tuple(x.headway for x in config.vehicles),
        standstill=tuple(x.standstill for x in config.vehicles),
        length=tuple(x.length for x in config.vehicles),
        delay=config.delay,
        threshold=threshold,
        sets=sets,
        phases=tuple(phases),
        union=union,
        present0=tuple(i in base for i in range(n)),
        lanes0=tuple(0 if i in base else 1 for i in range(n)),
        p_init=tuple(float(x) for x in p),
        v_init=tuple(float(x) for x in v),
        traffic=traffic,
    )


def _initial(config: Config, present: frozenset[int]) -> tuple[list[float], list[float]]:
    """Initial positions and speeds (see the module docstring)."""
    p0, v0 = initial_state(config)
    p, v = [float(x) for x in p0], [float(x) for x in v0]
    init = config.sim.initial
    if init is not None and init.positions is not None:
        return p, v
    veh = config.vehicles
    behind = {m.vehicle: m.behind for m in config.maneuvers if m.kind == "join"}
    ahead = 0  # the nearest present slot ahead
    for i in range(1, config.n):
        slot = p[ahead] - veh[ahead].length - (veh[i].headway * v[i] + veh[i].standstill)
        if i in present:
            p[i] = slot
            ahead = i
        else:
            p[i] = slot - behind[i]
    return p, v
