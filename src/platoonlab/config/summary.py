"""What a validated config describes, in one paragraph or one JSON object.

``platoonlab check`` prints it: the platoon (vehicles, topology), the law and its gains, the
channel (delay Δ, jitter, loss), the leader's profile, the simulation and which optional
tables the file sets (the others take their defaults). Units: s, Hz.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from typing import Any

from platoonlab.config.comms import loss_table, model_name
from platoonlab.config.model import Config


def _value(value: Any) -> str:
    """A gain as text: numbers in ``%g``, anything else (a custom law's list) as JSON."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return value
    return json.dumps(value)


@dataclass(frozen=True)
class Summary:
    """The headline facts of one config (build with :meth:`of`)."""

    source: str | None
    vehicles: int  # leader included
    topology: str
    predecessors: int | None  # r of MPF
    links: int  # directed sender -> receiver links
    controller: str
    gains: dict[str, Any]  # follower 1's gains
    gains_per_vehicle: bool  # some [[vehicles]] override differs
    controller_rate: float | None  # [Hz]; None: every step
    fallback: str
    delay: float  # Δ [s]
    jitter: str | None
    loss: str | None
    beacon_rate: float | None  # [Hz]; None: every step
    leader: tuple[str, ...]  # segment kinds in order
    duration: float  # [s]
    dt: float  # [s]
    engine: str
    tables: tuple[str, ...]  # optional tables set in the file
    maneuvers: tuple[str, ...] = ()  # "join of slot 3 at 5 s", in [[maneuvers]] order

    @classmethod
    def of(cls, config: Config, source: str | None = None) -> Summary:
        raw = config.raw
        comms = raw.comms
        jitter = None
        if comms.jitter is not None:
            params = comms.jitter.model_dump(exclude={"dist"})
            jitter = comms.jitter.dist + " " + ", ".join(f"{k} {v:g} s" for k, v in params.items())
        loss = None
        table = getattr(comms, loss_table(model_name(comms.loss_model)))
        if table is not None:
            values = ", ".join(f"{k} {v:g}" for k, v in table.model_dump().items())
            loss = f"{comms.loss_model} ({values})"
        elif comms.loss > 0:
            loss = f"bernoulli {comms.loss:g}"
        first = config.vehicles[1].gains
        return cls(
            source=source
            if source is not None
            else (str(config.source) if config.source else None),
            vehicles=config.n,
            topology=raw.platoon.topology or "explicit",
            predecessors=raw.platoon.predecessors,
            links=len(config.topology.links()),
            controller=raw.controller.kind,
            gains=first.model_dump(mode="json"),
            gains_per_vehicle=any(v.gains != first for v in config.vehicles[2:]),
            controller_rate=raw.controller.rate,
            fallback=raw.fallback.kind,
            delay=comms.delay,
            jitter=jitter,
            loss=loss,
            beacon_rate=comms.rate,
            leader=tuple(seg.kind for seg in raw.leader.segments),
            duration=raw.sim.duration,
            dt=raw.sim.dt,
            engine=raw.sim.engine,
            tables=raw.tables,
            maneuvers=tuple(
                f"{m.kind} of slot {m.vehicle} at {m.start:g} s" for m in raw.maneuvers
            ),
        )

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable (lists for tuples)."""
        out = asdict(self)
        out["leader"] = list(self.leader)
        out["tables"] = list(self.tables)
        out["maneuvers"] = list(self.maneuvers)
        return out

    def render(self) -> str:
        """One paragraph (no trailing newline)."""
        gains = ", ".join(f"{k} {_value(v)}" for k, v in self.gains.items())
        law = f"controller {self.controller}" + (f" ({gains})" if gains else "")
        if self.gains_per_vehicle:
            law += " with per-vehicle gains"
        if self.controller_rate is not None:
            law += f" at {self.controller_rate:g} Hz"
        channel = f"delay {self.delay:g} s"
        channel += f", jitter {self.jitter}" if self.jitter else ", no jitter"
        channel += f", loss {self.loss}" if self.loss else ", no loss"
        if self.beacon_rate is not None:
            channel += f", beacons at {self.beacon_rate:g} Hz"
        leader = (
            f"{len(self.leader)} segment{'s' if len(self.leader) != 1 else ''}"
            f" ({', '.join(self.leader)})"
            if self.leader
            else "cruising (no segments)"
        )
        tables = ", ".join(self.tables) if self.tables else "none (all defaults)"
        followers = self.vehicles - 1
        topology = self.topology
        if self.predecessors is not None:
            topology += f" with r = {self.predecessors}"
        return (
            f"{self.source or 'config'}: valid. {self.vehicles} vehicles (the leader and"
            f" {followers} follower{'s' if followers != 1 else ''}), topology {topology}"
            f" ({self.links} links); {law}, fallback {self.fallback}; {channel}; leader:"
            f" {leader}; simulation of {self.duration:g} s at dt {self.dt:g} s on the"
            f" {self.engine} engine"
            + (f"; maneuvers: {', '.join(self.maneuvers)}" if self.maneuvers else "")
            + f". Optional tables set: {tables}."
        )
