"""What the platform's processes share about a config's world: the maneuver plan (when the
config has ``[[maneuvers]]``), the union topology the vehicles' links are built on, the
initial positions, speeds and lanes, and the traffic (cut-in intruders).

Without maneuvers this is the config as it is (:func:`platoonlab.scenario.initial_state`,
lane 0, ``[platoon]``'s topology, no traffic), so a plain platoon runs exactly as before.
With them it is :func:`platoonlab.maneuver.plan.build_plan` (one plan per config, cached):
traffic vehicle ``k`` is the ``k``-th cut-in of ``[[maneuvers]]`` (``plan.traffic[k]``), the
process :mod:`~.traffic` runs as principal ``traffic/<k>``. Pure code.
"""

from __future__ import annotations

import weakref

import numpy as np

from platoonlab import topology as topo
from platoonlab.config import Config
from platoonlab.control.base import FloatArray
from platoonlab.maneuver.plan import ManeuverPlan, build_plan
from platoonlab.runtime.replay import FRESHNESS
from platoonlab.runtime.validate import ACCEL_MARGIN, MAX_ACCEL, MAX_SPEED, SPEED_MARGIN, Bounds
from platoonlab.scenario import initial_state

_PLANS: dict[int, tuple[weakref.ref[Config], ManeuverPlan]] = {}
"""Plans by ``id(config)`` (a config is immutable; the weak reference tells a new config
that reuses a dead one's id)."""


def has_maneuvers(config: Config) -> bool:
    """Does ``config`` run ``[[maneuvers]]``?"""
    return bool(config.maneuvers)


def plan_of(config: Config) -> ManeuverPlan | None:
    """The maneuver plan of ``config`` (None without maneuvers); ConfigError if refused."""
    if not has_maneuvers(config):
        return None
    held = _PLANS.get(id(config))
    if held is not None and held[0]() is config:
        return held[1]
    plan = build_plan(config)
    _PLANS[id(config)] = (weakref.ref(config), plan)
    return plan


def topology_of(config: Config) -> topo.Topology:
    """The topology the links are built on: the union of every phase's, else the config's."""
    plan = plan_of(config)
    return plan.union if plan is not None else config.topology


def initial_world(config: Config) -> tuple[FloatArray, FloatArray, tuple[int, ...]]:
    """Initial positions [m], speeds [m/s] and lanes of the platoon's slots."""
    plan = plan_of(config)
    if plan is None:
        p, v = initial_state(config)
        return p, v, (0,) * config.n
    return np.array(plan.p_init), np.array(plan.v_init), tuple(plan.lanes0)


def traffic_count(config: Config) -> int:
    """How many traffic processes a launch of ``config`` starts (one per cut-in)."""
    plan = plan_of(config)
    return len(plan.traffic) if plan is not None else 0


def traffic_lengths(config: Config) -> dict[int, float]:
    """Length [m] of each traffic vehicle ``k``."""
    plan = plan_of(config)
    return {k: x.length for k, x in enumerate(plan.traffic)} if plan is not None else {}


def traffic_bounds(config: Config) -> Bounds:
    """The physical bounds a traffic vehicle's truth is checked against (a car on the road:
    no reverse, the platform's speed and acceleration bounds)."""
    a_max = max(MAX_ACCEL, config.runtime.brake_decel, config.runtime.estop_decel)
    return Bounds(
        -SPEED_MARGIN,
        MAX_SPEED + SPEED_MARGIN,
        a_max + ACCEL_MARGIN,
        FRESHNESS * config.runtime.time_scale,
    )
