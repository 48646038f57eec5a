"""The whole document (:class:`RawConfig`) and the resolved, per-vehicle :class:`Config`.

:class:`RawConfig` is the TOML document validated table by table; :class:`Config` adds what
needs more than one table: the topology's neighbour sets, each vehicle's parameters with the
``[[vehicles]]`` overrides merged, and the controller classes. Build it with
:func:`~platoonlab.config.loading.parse` or :func:`~platoonlab.config.loading.load_config`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from pydantic import BaseModel, Field, model_validator

from platoonlab import topology as topo
from platoonlab.config.base import Section
from platoonlab.config.comms import CommsSection
from platoonlab.config.controller import ControllerSection, FallbackSection
from platoonlab.config.experiment import ExperimentSection
from platoonlab.config.faults import FaultSection, GapCheckSection
from platoonlab.config.leader import LeaderSection
from platoonlab.config.maneuvers import ManeuverSection, check_maneuvers
from platoonlab.config.platoon import PlatoonSection, SpacingSection
from platoonlab.config.ros1 import Ros1Section
from platoonlab.config.runtime import RuntimeSection
from platoonlab.config.safety import SafetySection
from platoonlab.config.sim import SimSection
from platoonlab.config.sumo import SumoSection
from platoonlab.config.vehicle import (
    LowlevelSection,
    SensorsSection,
    VehicleOverride,
    VehicleSection,
)
from platoonlab.errors import ConfigError

OPTIONAL_TABLES = (
    "fallback",
    "comms",
    "sensors",
    "lowlevel",
    "leader",
    "experiment",
    "runtime",
    "ros1",
    "sumo",
    "safety",
    "vehicles",
    "faults",
    "gap_check",
    "maneuvers",
)
"""The top-level tables a document may leave out (their defaults apply)."""


class RawConfig(Section):
    """The TOML document, structurally validated."""

    platoon: PlatoonSection
    vehicle: VehicleSection
    spacing: SpacingSection
    controller: ControllerSection
    fallback: FallbackSection = FallbackSection()
    comms: CommsSection = CommsSection()
    sensors: SensorsSection = SensorsSection()
    lowlevel: LowlevelSection = LowlevelSection()
    leader: LeaderSection = LeaderSection()
    sim: SimSection
    experiment: ExperimentSection = ExperimentSection()
    runtime: RuntimeSection = RuntimeSection()
    ros1: Ros1Section = Ros1Section()
    sumo: SumoSection = SumoSection()
    safety: SafetySection = SafetySection()
    vehicles: tuple[VehicleOverride, ...] = Field(default=(), strict=False)
    faults: tuple[FaultSection, ...] = Field(default=(), strict=False)
    gap_check: GapCheckSection = GapCheckSection()
    maneuvers: tuple[ManeuverSection, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _faulted_vehicles(self) -> RawConfig:
        for k, fault in enumerate(self.faults):
            if fault.vehicle >= self.platoon.vehicles:
                raise ValueError(
                    f"faults[{k}].vehicle: must be a follower (1..{self.platoon.vehicles - 1}),"
                    f" got {fault.vehicle}"
                )
        return self

    @model_validator(mode="after")
    def _maneuvers(self) -> RawConfig:
        if not self.maneuvers:
            return self
        check_maneuvers(self.maneuvers, self.platoon.vehicles, self.sim.duration)
        if self.gap_check.active(faults=bool(self.faults)):
            raise ValueError(
                "maneuvers: not with [gap_check] on (a cut-in looks like a radar fault to the"
                " gap check); set gap_check.enabled = false"
            )
        return self

    @property
    def tables(self) -> tuple[str, ...]:
        """The optional tables written in the document (:data:`OPTIONAL_TABLES` order)."""
        return tuple(name for name in OPTIONAL_TABLES if name in self.model_fields_set)


@dataclass(frozen=True)
class VehicleParams:
    """Everything that is specific to one vehicle, defaults and overrides merged."""

    index: int
    tau: float
    length: float
    headway: float
    standstill: float
    gains: BaseModel
    accel_limits: tuple[float, float] | None
    max_speed: float | None
    allow_reverse: bool


@dataclass(frozen=True)
class Config:
    """A validated platoon description (build with :func:`load_config` or :func:`parse`)."""

    raw: RawConfig
    topology: topo.Topology
    vehicles: tuple[VehicleParams, ...]
    controller_cls: Any
    fallback_cls: Any
    fallback_gains: BaseModel
    source: Path | None = None

    # Convenience views of the sections ------------------------------------------
    @property
    def platoon(self) -> PlatoonSection:
        return self.raw.platoon

    @property
    def controller(self) -> ControllerSection:
        return self.raw.controller

    @property
    def comms(self) -> CommsSection:
        return self.raw.comms

    @property
    def sensors(self) -> SensorsSection:
        return self.raw.sensors

    @property
    def lowlevel(self) -> LowlevelSection:
        return self.raw.lowlevel

    @property
    def runtime(self) -> RuntimeSection:
        return self.raw.runtime

    @property
    def ros1(self) -> Ros1Section:
        return self.raw.ros1

    @property
    def sumo(self) -> SumoSection:
        return self.raw.sumo

    @property
    def safety(self) -> SafetySection:
        return self.raw.safety

    @property
    def faults(self) -> tuple[FaultSection, ...]:
        return self.raw.faults

    @property
    def gap_check(self) -> GapCheckSection:
        return self.raw.gap_check

    @property
    def maneuvers(self) -> tuple[ManeuverSection, ...]:
        return self.raw.maneuvers

    @property
    def leader(self) -> LeaderSection:
        return self.raw.leader

    @property
    def sim(self) -> SimSection:
        return self.raw.sim

    @property
    def experiment(self) -> ExperimentSection:
        return self.raw.experiment

    @property
    def spacing(self) -> SpacingSection:
        return self.raw.spacing

    @property
    def n(self) -> int:
        """Number of vehicles, leader included."""
        return self.raw.platoon.vehicles

    @property
    def delay(self) -> float:
        """Uniform communication delay Δ [s]."""
        return self.raw.comms.delay

    @property
    def base_dir(self) -> Path:
        return self.source.parent if self.source is not None else Path.cwd()

    def gain(self, name: str) -> tuple[float, ...]:
        """The per-vehicle values of controller gain ``name`` (the leader's included)."""
        return tuple(float(getattr(v.gains, name)) for v in self.vehicles)

    def to_dict(self) -> dict[str, Any]:
        """The config as parsed (JSON-serialisable, with aliases as written in TOML)."""
        return self.raw.model_dump(mode="json", by_alias=True, exclude_none=True)

    def replace(self, updates: Mapping[str, Any]) -> Config:
        """A new config with dotted-path values replaced (``{"controller.kp": 0.2}``)."""
        from platoonlab.config.loading import parse  # parse builds Config: imported late

        data = self.to_dict()
        for path, value in updates.items():
            set_path(data, path, value)
        return parse(data, source=self.source)


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``path = "a.b.c"`` (``vehicles[2].kp`` indexes)."""
    parts = path.split(".")
    node: Any = data
    for k, part in enumerate(parts):
        name, _, idx = part.partition("[")
        last = k == len(parts) - 1
        if idx:
            seq = node.setdefault(name, [])
            i = int(idx.rstrip("]"))
            if not 0 <= i < len(seq):
                raise ConfigError(f"{path}: index {i} out of range (0..{len(seq) - 1})")
            if last:
                seq[i] = value
            else:
                node = seq[i]
        elif last:
            node[name] = value
        else:
            if not isinstance(node.get(name, {}), dict):
                raise ConfigError(f"{path}: {name!r} is not a table")
            node = node.setdefault(name, {})
