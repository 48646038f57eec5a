"""What of a config Plexe's PLOEG and ACC (SUMO's ``CC`` model) can run, checked before SUMO.

Plexe's laws (``MSCFModel_CC::_ploeg``, ``_acc``) compute a follower's command at every
SUMO step from SUMO's true state: its radar (the leader's gap and speed), the own speed
and acceleration, and for PLOEG the predecessor's command as last fed through ``ccpsa``.
The ``plexe`` driver (:mod:`platoonlab.sumo.drivers`) feeds that command with the config's
uniform delay. Everything else our engine models has no counterpart there, so a config
that uses it cannot be compared with Plexe; :func:`check_expressible` names the first such
key in one :class:`~platoonlab.errors.ConfigError` line.
"""

from __future__ import annotations

import math

from platoonlab.config import Config
from platoonlab.errors import ConfigError
from platoonlab.sumo import cc

KINDS = ("ploeg", "acc")
"""Our controllers that have a Plexe counterpart."""

DELAY_TOL = 1e-9  # a delay counts as a multiple of dt within this many steps [-]


def feed_lag(config: Config) -> int:
    """The communication delay in SUMO steps, ``Δ / dt`` (a whole number, checked by
    :func:`check_expressible`)."""
    return round(config.comms.delay / config.sim.dt)


def _acc_headway(config: Config, i: int) -> float:
    veh = config.vehicles[i]
    h = getattr(veh.gains, "headway", None)
    return float(veh.headway if h is None else h)


def _check_comms(config: Config) -> None:
    comms = config.comms
    for key, used in (
        ("jitter", comms.jitter is not None),
        ("rate", comms.rate is not None),
        ("loss", comms.loss > 0.0 or comms.loss_model != "bernoulli"),
        ("links", bool(comms.links)),
    ):
        if used:
            raise ConfigError(
                f"comms.{key}: Plexe's controllers get the predecessor's data at every step"
                " with a fixed delay only; remove it to compare with Plexe"
            )
    steps = comms.delay / config.sim.dt
    if abs(steps - round(steps)) > DELAY_TOL:
        raise ConfigError(
            f"comms.delay: must be a multiple of sim.dt ({config.sim.dt:g} s) to be fed to"
            f" Plexe step by step, got {comms.delay:g}"
        )
    if comms.timeout is not None and comms.timeout < comms.delay:
        raise ConfigError(
            f"comms.timeout: Plexe has no fallback; must be >= comms.delay ({comms.delay:g} s),"
            f" got {comms.timeout:g}"
        )
    if comms.delay > 0.0 and config.controller.delay_own_state:
        raise ConfigError(
            "controller.delay_own_state: Plexe's laws read the own speed and acceleration"
            " undelayed; set it to false to compare with Plexe"
        )


def _check_vehicles(config: Config, kind: str) -> None:
    for name, value in config.raw.sensors.model_dump().items():
        if value != 0.0:
            raise ConfigError(
                f"sensors.{name}: Plexe's laws read SUMO's true state; must be 0, got {value:g}"
            )
    if config.raw.lowlevel.jerk_limit is not None:
        raise ConfigError("lowlevel.jerk_limit: Plexe's CC model has no jerk limit; remove it")
    if config.controller.rate is not None:
        raise ConfigError("controller.rate: Plexe's laws run at every SUMO step; remove it")
    neighbors = config.topology.neighbors
    explicit = config.platoon.neighbors is not None
    topology_key = "platoon.neighbors" if explicit else "platoon.topology"
    for veh in config.vehicles[1:]:
        i = veh.index
        if veh.allow_reverse:
            raise ConfigError(f"vehicle.allow_reverse: SUMO never reverses (vehicle {i})")
        if abs(veh.standstill - cc.PLEXE_STANDSTILL) > 1e-12:
            raise ConfigError(
                f"spacing.standstill: Plexe's {kind} uses {cc.PLEXE_STANDSTILL:g} m,"
                f" got {veh.standstill:g} (vehicle {i})"
            )
        if kind == "ploeg" and i - 1 not in neighbors[i]:
            raise ConfigError(
                f"{topology_key}: Plexe's PLOEG needs the predecessor's data (vehicle {i}"
                f" does not receive vehicle {i - 1})"
            )
        if kind == "acc":
            h = _acc_headway(config, i)
            kv = float(veh.gains.kv)  # type: ignore[attr-defined]
            if h <= 0 or abs(kv * h - 1.0) > 1e-9:
                raise ConfigError(
                    f"controller.kv: Plexe's ACC has kv = 1/h = {1 / h if h else math.inf:g},"
                    f" got {kv:g} (vehicle {i})"
                )


def check_expressible(config: Config) -> None:
    """:class:`ConfigError` naming the first key of ``config`` that Plexe's PLOEG or ACC
    cannot run as our engine does (see the module docstring)."""
    kind = config.controller_cls.kind
    if kind not in KINDS:
        raise ConfigError(
            f"controller.kind: Plexe runs {' or '.join(repr(k) for k in KINDS)}, got {kind!r}"
        )
    _check_comms(config)
    _check_vehicles(config, kind)
