"""One typed, validated configuration for analysis, simulation and the runtime.

A platoon is described once in TOML and validated once, here, into frozen objects.
Unknown keys are rejected; every error names the dotted path of the field, the value and
the rule (``controller.kp: must be > 0, got -0.1``) and is raised as :class:`ConfigError`.

Units are SI throughout: m, s, m/s, m/s^2, Hz, rad/s.
"""

from __future__ import annotations

import json
import math
import tomllib
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from platoonlab import bounds as lim
from platoonlab import topology as topo
from platoonlab.control import registry
from platoonlab.errors import ConfigError
from platoonlab.redact import REDACTED, SECRET_FIELDS
from platoonlab.ros1.settings import Ros1Section

Probability = Annotated[float, Field(ge=0, le=1)]

# Bounded quantities (the reasons are in platoonlab.bounds). Every number must also be
# finite: the base Section sets allow_inf_nan=False and parse() rejects inf and nan in any
# table, the controller's gains and the [[vehicles]] overrides included.
Tau = Annotated[float, Field(ge=lim.TAU_MIN, le=lim.TAU_MAX)]  # [s]
Headway = Annotated[float, Field(ge=0, le=lim.HEADWAY_MAX)]  # [s]
Distance = Annotated[float, Field(ge=0, le=lim.DISTANCE_MAX)]  # [m]
PosDistance = Annotated[float, Field(gt=0, le=lim.DISTANCE_MAX)]  # [m]
Offset = Annotated[float, Field(ge=-lim.DISTANCE_MAX, le=lim.DISTANCE_MAX)]  # [m]
Position = Annotated[float, Field(ge=-lim.POSITION_MAX, le=lim.POSITION_MAX)]  # [m]
Speed = Annotated[float, Field(ge=-lim.SPEED_MAX, le=lim.SPEED_MAX)]  # [m/s]
PosSpeed = Annotated[float, Field(gt=0, le=lim.SPEED_MAX)]  # [m/s]
NonNegSpeed = Annotated[float, Field(ge=0, le=lim.SPEED_MAX)]  # [m/s]
Accel = Annotated[float, Field(ge=-lim.ACCEL_MAX, le=lim.ACCEL_MAX)]  # [m/s^2]
PosAccel = Annotated[float, Field(gt=0, le=lim.ACCEL_MAX)]  # [m/s^2]
NonNegAccel = Annotated[float, Field(ge=0, le=lim.ACCEL_MAX)]  # [m/s^2]
Delay = Annotated[float, Field(ge=0, le=lim.DELAY_MAX)]  # [s]
PosDelay = Annotated[float, Field(gt=0, le=lim.DELAY_MAX)]  # [s]
Time = Annotated[float, Field(ge=0, le=lim.DURATION_MAX)]  # [s]
PosTime = Annotated[float, Field(gt=0, le=lim.DURATION_MAX)]  # [s]
ClockOffset = Annotated[float, Field(ge=-lim.DURATION_MAX, le=lim.DURATION_MAX)]  # [s]
Rate = Annotated[float, Field(gt=0, le=lim.RATE_MAX)]  # [Hz]
Omega = Annotated[float, Field(gt=0, le=lim.OMEGA_MAX)]  # [rad/s]
Phase = Annotated[float, Field(ge=-lim.PHASE_MAX, le=lim.PHASE_MAX)]  # [rad]
Wall = Annotated[float, Field(gt=0, le=lim.WALL_MAX)]  # [s, wall clock]


class Section(BaseModel):
    """Base of every config table: strict types, frozen, unknown keys rejected, finite."""

    model_config = ConfigDict(
        extra="forbid", frozen=True, strict=True, populate_by_name=True, allow_inf_nan=False
    )


# --------------------------------------------------------------------------- platoon
class PlatoonSection(Section):
    vehicles: int = Field(
        ge=2, le=lim.VEHICLES_MAX, description="vehicles in the platoon, leader included"
    )
    topology: str | None = Field(default=None, description="pf, plf, bd, bdl, tpf, tplf, mpf")
    predecessors: int | None = Field(default=None, ge=1, description="r of MPF")
    neighbors: dict[str, list[int]] | None = Field(default=None, description="explicit sets")

    @model_validator(mode="after")
    def _check(self) -> PlatoonSection:
        if self.topology is None and self.neighbors is None:
            raise ValueError("topology: required (or give 'neighbors')")
        known = (*topo.NAMED, "mpf", "explicit")
        if self.topology is not None and self.topology not in known:
            raise ValueError(
                f"topology: unknown topology {self.topology!r} (known: {', '.join(known)})"
            )
        if self.neighbors is not None and self.topology not in (None, "explicit"):
            raise ValueError(f"neighbors: only with topology 'explicit', got {self.topology!r}")
        if self.predecessors is not None and self.predecessors >= self.vehicles:
            raise ValueError(
                f"predecessors: must be < platoon.vehicles ({self.vehicles}),"
                f" got {self.predecessors}"
            )
        if self.predecessors is not None and self.topology not in ("mpf",):
            raise ValueError(f"predecessors: only with topology 'mpf', got {self.topology!r}")
        return self

    def build(self) -> topo.Topology:
        """The neighbour sets this section describes."""
        if self.neighbors is not None:
            parsed: dict[int, list[int]] = {}
            for key, nbrs in self.neighbors.items():
                if not key.isdigit():
                    raise ConfigError(
                        f"platoon.neighbors.{key_text(key)}: keys must be vehicle indices"
                    )
                parsed[int(key)] = nbrs
            return topo.explicit(self.vehicles, parsed)
        assert self.topology is not None  # guaranteed by _check
        return topo.make(self.topology, self.vehicles, self.predecessors)


# --------------------------------------------------------------------------- vehicle
class VehicleSection(Section):
    tau: Tau = Field(description="powertrain lag [s] (eq. vehicel_model)")
    length: Distance = Field(default=0.0, description="vehicle length [m]")
    accel_limits: tuple[Accel, Accel] | None = Field(
        default=None, strict=False, description="[min, max] acceleration [m/s^2]"
    )
    max_speed: PosSpeed | None = Field(default=None, description="top speed [m/s]")
    allow_reverse: bool = Field(default=False, description="may the speed go below 0")

    @model_validator(mode="after")
    def _check(self) -> VehicleSection:
        if self.accel_limits is not None:
            lo, hi = self.accel_limits
            if not lo < 0 < hi:
                raise ValueError(f"accel_limits: must satisfy min < 0 < max, got [{lo}, {hi}]")
        return self


class SpacingSection(Section):
    policy: Literal["cth"] = "cth"
    headway: Headway = Field(description="time headway h [s]")
    standstill: PosDistance = Field(description="standstill gap d [m]")


class ControllerSection(BaseModel):
    """``[controller]``: common keys here, the gains validated by the controller's model."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=True, allow_inf_nan=False)

    kind: str = "linear"
    rate: Rate | None = Field(default=None, description="high-level rate [Hz]; none: every step")
    delay_own_state: bool = Field(default=True, description="own states also delayed by Δ")
    assumed_tau: Tau | None = Field(default=None, description="τ the controller believes [s]")


class FallbackSection(BaseModel):
    """``[fallback]``: the controller used when neighbour data times out (ACC by default)."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=True, allow_inf_nan=False)

    kind: str = "acc"


# --------------------------------------------------------------------------- comms
class UniformJitter(Section):
    dist: Literal["uniform"]
    max: Delay = Field(description="extra delay drawn from U(0, max) [s]")


class NormalJitter(Section):
    dist: Literal["normal"]
    std: Delay = Field(description="std of the extra delay (total delay kept >= 0) [s]")


class ExponentialJitter(Section):
    dist: Literal["exponential"]
    mean: Delay = Field(description="mean of the exponential extra delay [s]")


Jitter = Annotated[UniformJitter | NormalJitter | ExponentialJitter, Field(discriminator="dist")]


class GilbertElliott(Section):
    """Two-state Markov loss: per packet, good→bad with ``p_gb``, bad→good with ``p_bg``."""

    p_gb: Probability
    p_bg: Probability
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0


class LinkSection(Section):
    """Per-link override of ``[comms]`` for the link ``from -> to``."""

    sender: int = Field(alias="from", ge=0)
    receiver: int = Field(alias="to", ge=0)
    delay: Delay | None = None
    jitter: Jitter | None = None
    rate: Rate | None = None
    loss: Annotated[float, Field(ge=0, lt=1)] | None = None
    loss_model: Literal["bernoulli", "gilbert-elliott"] | None = None
    gilbert_elliott: GilbertElliott | None = None


class CommsSection(Section):
    delay: Delay = Field(default=0.0, description="uniform delay Δ [s]")
    jitter: Jitter | None = None
    rate: Rate | None = Field(default=None, description="beacon rate [Hz]; none: every step")
    loss: Annotated[float, Field(ge=0, lt=1)] = Field(default=0.0, description="Bernoulli p")
    loss_model: Literal["bernoulli", "gilbert-elliott"] = "bernoulli"
    gilbert_elliott: GilbertElliott | None = None
    stale: Literal["hold", "predict"] = "hold"
    timeout: PosDelay | None = Field(default=None, description="age after which to fall back [s]")
    seed: int = 0
    links: tuple[LinkSection, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _check(self) -> CommsSection:
        if self.loss_model == "gilbert-elliott" and self.gilbert_elliott is None:
            raise ValueError("gilbert_elliott: required when loss_model = 'gilbert-elliott'")
        for k, link in enumerate(self.links):
            model = link.loss_model or self.loss_model
            if (
                model == "gilbert-elliott"
                and (link.gilbert_elliott or self.gilbert_elliott) is None
            ):
                raise ValueError(f"links[{k}].gilbert_elliott: required for 'gilbert-elliott'")
        return self


class SensorsSection(Section):
    gap_noise: Distance = Field(default=0.0, description="std of the range sensor [m]")
    gap_bias: Offset = Field(default=0.0, description="bias of the range sensor [m]")
    speed_noise: NonNegSpeed = Field(default=0.0, description="std of odometry speed [m/s]")
    speed_bias: Speed = Field(default=0.0, description="bias of odometry speed [m/s]")
    accel_noise: NonNegAccel = Field(default=0.0, description="std of the IMU [m/s^2]")
    accel_bias: Accel = Field(default=0.0, description="bias of the IMU [m/s^2]")


class LowlevelSection(Section):
    rate: Rate = Field(default=50.0, description="low-level loop rate [Hz]")
    jerk_limit: Annotated[float, Field(gt=0, le=lim.JERK_MAX)] | None = Field(
        default=None, description="max |du/dt| [m/s^3]"
    )


# --------------------------------------------------------------------------- leader
class StepSegment(Section):
    kind: Literal["step"]
    start: Time
    end: Time | None = None
    value: Accel


class RampSegment(Section):
    kind: Literal["ramp"]
    start: Time
    end: Time
    value: Accel = Field(description="value reached at 'end' [m/s^2]")
    hold: bool = Field(default=True, description="keep 'value' after 'end'")


class SineSegment(Section):
    kind: Literal["sine"]
    start: Time = 0.0
    end: Time | None = None
    amplitude: Accel
    omega: Omega
    phase: Phase = 0.0


class HalfSineSegment(Section):
    kind: Literal["half-sine"]
    start: Time
    amplitude: Accel
    omega: Omega


class BrakeToStopSegment(Section):
    kind: Literal["brake-to-stop"]
    start: Time
    value: Annotated[float, Field(ge=-lim.ACCEL_MAX, lt=0)]


class TrajectorySegment(Section):
    kind: Literal["trajectory"]
    file: str = Field(description="CSV with columns t and a (or v); relative to the config")
    column: Literal["a", "v"] = "a"
    start: Time = 0.0


Segment = Annotated[
    StepSegment
    | RampSegment
    | SineSegment
    | HalfSineSegment
    | BrakeToStopSegment
    | TrajectorySegment,
    Field(discriminator="kind"),
]
SEGMENT_KINDS = ("step", "ramp", "sine", "half-sine", "brake-to-stop", "trajectory")


class LeaderSection(Section):
    segments: tuple[Segment, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _check(self) -> LeaderSection:
        for k, seg in enumerate(self.segments):
            end = getattr(seg, "end", None)
            if end is not None and end <= seg.start:
                raise ValueError(f"segments[{k}].end: must be > start ({seg.start}), got {end}")
        return self


# --------------------------------------------------------------------------- sim
class InitialSection(Section):
    positions: tuple[Position, ...] | None = Field(default=None, strict=False)
    speeds: tuple[Speed, ...] | None = Field(default=None, strict=False)


class SimSection(Section):
    duration: PosTime = Field(description="simulated time [s]")
    dt: Annotated[float, Field(ge=lim.DT_MIN)] = Field(description="integration step [s]")
    stop_on_collision: bool = True
    initial: InitialSection | None = None
    engine: Literal["native", "sumo"] = Field(
        default="native", description="the compiled engine, or SUMO co-simulation"
    )

    @model_validator(mode="after")
    def _check(self) -> SimSection:
        if self.dt > self.duration:
            raise ValueError(f"dt: must be <= duration ({self.duration}), got {self.dt}")
        return self


# --------------------------------------------------------------------------- experiment
class SignalSection(Section):
    """Where one recorded signal of every vehicle is in a bag."""

    topic: str = Field(
        min_length=1, description="topic; '{ns}' is the vehicle's namespace, '{i}' its index"
    )
    field: str = Field(
        min_length=1,
        description="dotted path in the message ('twist.twist.linear.x'; 'forward' for the"
        " front beam of a LaserScan); unit of the message (m, m/s, m/s^2)",
    )
    stamp: str | None = Field(
        default=None,
        description="field holding the sample time [s] (a Time, seconds, or '*_ns' in ns);"
        " default header.stamp if the message has one, else the log time",
    )


class V2VSection(Section):
    """Where the V2V messages vehicle ``i`` received are (one topic per sender or shared)."""

    topic: str = Field(
        min_length=1,
        description="topic; '{ns}', '{i}' the receiver, '{sender_ns}', '{sender}' the sender",
    )
    sender: str | None = Field(
        default=None, description="field holding the sender's index if the topic is shared"
    )
    seq: str = Field(default="header.seq", description="field holding the sequence number")
    stamp: str = Field(default="header.stamp", description="field holding the send stamp [s]")


class ExperimentSection(Section):
    """``[experiment]``: how to read a recorded run (``platoonlab compare`` / ``identify``)."""

    preset: Literal["auto", "platoonlab", "ros"] = Field(
        default="auto",
        description="topic defaults: our own bags, a typical ROS robot, or detect from the bag",
    )
    namespaces: tuple[str, ...] | None = Field(
        default=None,
        strict=False,
        description="namespace of each vehicle, leader first (ros preset: /robot1, /robot2, ...)",
    )
    position: SignalSection | None = Field(default=None, description="position [m]")
    speed: SignalSection | None = Field(default=None, description="speed [m/s]")
    acceleration: SignalSection | None = Field(default=None, description="acceleration [m/s^2]")
    command: SignalSection | None = Field(default=None, description="command [m/s^2 or m/s]")
    range: SignalSection | None = Field(default=None, description="range sensor [m]")
    v2v: V2VSection | None = Field(default=None, description="received V2V messages")
    command_kind: Literal["acceleration", "speed"] | None = Field(
        default=None, description="the command is u [m/s^2] or a speed set-point [m/s]"
    )
    stamps: Literal["header", "log"] = Field(
        default="header", description="time of a sample: header.stamp if present, or log time"
    )
    range_offset: Distance = Field(
        default=0.0, description="range sensor mounted this far behind the front bumper [m]"
    )
    clock_offsets: Annotated[tuple[ClockOffset, ...], Field(strict=False)] | str | None = Field(
        default=None,
        description="each vehicle's clock minus the leader's [s]; 'estimate' from the data",
    )
    rate: Rate = Field(default=50.0, description="resampling rate [Hz]")

    @model_validator(mode="after")
    def _check(self) -> ExperimentSection:
        if isinstance(self.clock_offsets, str) and self.clock_offsets != "estimate":
            raise ValueError(
                "clock_offsets: must be a list of offsets [s] or 'estimate',"
                f" got {self.clock_offsets!r}"
            )
        return self


# --------------------------------------------------------------------------- runtime
class RuntimeSection(Section):
    """``[runtime]``: the real-time platform (``platoonlab launch``): bus, clock, keys, GCS.

    Platform time runs ``time_scale`` times faster than the wall clock; every rate and delay
    of the other sections is in platform time. Liveness (heartbeats) and bag segments are
    in wall-clock time.
    """

    platoon_id: str = Field(
        default="platoon",
        pattern=r"^[A-Za-z][A-Za-z0-9_]*$",
        description="name of the platoon in the Zenoh key expressions platoon/<id>/...",
    )
    gcs_listen: str | None = Field(
        default=None,
        description="Zenoh endpoint of the GCS backend (tcp/127.0.0.1:7447);"
        " none: launch picks a free loopback port",
    )
    vehicle_listen: tuple[str, ...] | None = Field(
        default=None,
        strict=False,
        description="Zenoh endpoint of each vehicle, leader first; none: free loopback ports",
    )
    connect: tuple[str, ...] = Field(
        default=(), strict=False, description="extra endpoints every process connects to"
    )
    multicast_scouting: bool = Field(default=False, description="Zenoh multicast discovery")
    time_scale: Annotated[float, Field(gt=0, le=lim.TIME_SCALE_MAX)] = Field(
        default=1.0, description="platform seconds per wall-clock second [-]; > 1 compresses"
    )
    key: str | None = Field(default=None, min_length=16, description="HMAC-SHA256 key")
    key_env: str = Field(
        default="PLATOONLAB_KEY", description="environment variable holding the key"
    )
    gcs_host: str = Field(default="127.0.0.1", description="address the GCS web page binds")
    gcs_port: int = Field(default=8765, ge=0, le=65535, description="port of the GCS page")
    gap_alarm: PosDistance | None = Field(
        default=None, description="GCS alarm below this gap [m]; none: the smallest standstill"
    )
    heartbeat_period: Wall = Field(default=0.2, description="heartbeat period [s, wall clock]")
    heartbeat_timeout: Wall = Field(
        default=1.0, description="silence after which a vehicle is lost [s, wall clock]"
    )
    gcs_timeout: Wall = Field(
        default=10.0,
        description="GCS heartbeat silence after which a vehicle stops on its own [s, wall"
        " clock]; longer than heartbeat_timeout, so a slow GCS host does not stop the platoon",
    )
    gap_timeout: PosDelay = Field(
        default=0.5, description="age after which the range sensor counts as lost [s]"
    )
    brake_decel: PosAccel = Field(default=1.0, description="deceleration of a safe stop [m/s^2]")
    estop_decel: PosAccel = Field(default=3.0, description="deceleration of an e-stop [m/s^2]")
    bag_segment: Wall = Field(
        default=2.0, description="length of one closed bag segment [s, wall clock]"
    )
    adapter: str = Field(default="sim", description="hardware adapter of every vehicle")
    adapters: dict[str, str] = Field(
        default_factory=dict, description="per-vehicle adapter, keyed by vehicle index"
    )


# --------------------------------------------------------------------------- sumo
class SumoHumans(Section):
    """``[sumo.humans]``: Krauss drivers on lane 1 (see :mod:`platoonlab.sumo.traffic`)."""

    vehicles: int = Field(default=5, ge=1, le=lim.VEHICLES_MAX, description="count")
    spacing: PosDistance = Field(default=40.0, description="between them [m]")
    ahead: Offset = Field(default=20.0, description="first one ahead of the leader [m]")
    speed: NonNegSpeed = Field(default=0.0, description="initial speed [m/s]")
    sigma: float = Field(default=0.5, ge=0, le=1, description="Krauss imperfection [-]")
    max_speed: PosSpeed = Field(default=30.0, description="[m/s]")
    length: PosDistance = Field(default=4.5, description="[m]")


class SumoCutIn(Section):
    """``[sumo.cut_in]``: a vehicle changes into the platoon's lane."""

    at: Time = Field(description="time of the lane change [s]")
    ahead_of: int = Field(ge=1, le=lim.VEHICLES_MAX, description="the follower it cuts in front of")
    length: PosDistance = Field(default=4.5, description="[m]")
    duration: Time = Field(default=0.0, description="lane-change duration [s]")


class SumoSection(Section):
    """``[sumo]``: how ``--engine sumo`` runs the platoon (extra ``[sumo]``)."""

    net: str | None = Field(default=None, description="a .net.xml, relative to the config")
    route: tuple[str, ...] | None = Field(
        default=None, strict=False, min_length=1, description="the platoon's edges in order"
    )
    step_method: Literal["ballistic", "euler"] = Field(
        default="ballistic", description="SUMO's position update"
    )
    driver: str = Field(
        default="platoonlab",
        description="who computes the commands: our laws, or 'plexe' (Plexe's PLOEG/ACC)",
    )
    humans: SumoHumans | None = None
    cut_in: SumoCutIn | None = None


class VehicleOverride(BaseModel):
    """One ``[[vehicles]]`` table: overrides for vehicle ``index``."""

    model_config = ConfigDict(extra="allow", frozen=True, strict=True, allow_inf_nan=False)

    index: int = Field(ge=0)
    tau: Tau | None = None
    length: Distance | None = None
    headway: Headway | None = None
    standstill: PosDistance | None = None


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
    vehicles: tuple[VehicleOverride, ...] = Field(default=(), strict=False)


# --------------------------------------------------------------------------- resolved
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


# --------------------------------------------------------------------------- errors
def key_text(key: str) -> str:
    """A key as it appears in a dotted path: quoted (JSON escapes) unless plain printable."""
    plain = key and key.isprintable() and not any(c in key for c in ".[] \"'")
    return key if plain else json.dumps(key)


def _fmt_loc(loc: Sequence[int | str]) -> str:
    out = ""
    for k, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif k > 0 and isinstance(loc[k - 1], int) and part in SEGMENT_KINDS:
            continue  # the tag of a discriminated union, not a field
        elif part in ("uniform", "normal", "exponential") and k > 0 and loc[k - 1] == "jitter":
            continue
        else:
            out += ("." if out else "") + key_text(part)
    return out


_TYPE_NAMES = {
    "int_type": "an integer",
    "float_type": "a number",
    "bool_type": "true or false",
    "string_type": "a string",
    "dict_type": "a table",
    "model_type": "a table",
    "list_type": "a list",
    "tuple_type": "a list",
    "int_from_float": "an integer",
}


def _fmt_error(err: Mapping[str, Any], prefix: str = "") -> str:
    loc = _fmt_loc(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if err["loc"] and str(err["loc"][-1]).lower() in SECRET_FIELDS:
        value = REDACTED  # a key that fails validation is still a secret
    msg: str
    if kind == "value_error":
        # Our own model validators write "field: rule"; lift the field into the path.
        text = str(ctx.get("error", err["msg"]))
        field, sep, rule = text.partition(": ")
        if sep and " " not in field:
            loc = f"{loc}.{field}" if loc else field
            msg = rule
        else:
            msg = text
    elif kind == "extra_forbidden":
        msg = "unknown key"
    elif kind == "finite_number":
        msg = f"must be finite, got {value!r}"
    elif kind == "missing":
        msg = "required key is missing"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {
            "greater_than": ">",
            "greater_than_equal": ">=",
            "less_than": "<",
            "less_than_equal": "<=",
        }[kind]
        bound = next(iter(ctx.values()))
        msg = f"must be {op} {bound:g}, got {value!r}"
    elif kind in _TYPE_NAMES:
        msg = f"must be {_TYPE_NAMES[kind]}, got {value!r}"
    elif kind in ("literal_error", "union_tag_invalid"):
        expected = ctx.get("expected") or ctx.get("expected_tags", "")
        got = ctx.get("tag", value)
        msg = f"must be one of {expected}, got {got!r}"
    elif kind == "union_tag_not_found":
        msg = f"needs the key {ctx.get('discriminator', 'kind')!s}"
    elif kind in {"too_short", "too_long"}:
        msg = f"wrong number of items, got {value!r}"
    else:
        msg = f"{err['msg'].lower()}, got {value!r}"
    path = ".".join(p for p in (prefix, loc) if p)
    return f"{path}: {msg}" if path else msg


def _validation(exc: ValidationError, prefix: str = "") -> ConfigError:
    # An unknown key usually explains a "missing" one next to it (a typo): report it first.
    errors = sorted(exc.errors(include_url=False), key=lambda e: e["type"] != "extra_forbidden")
    first = _fmt_error(errors[0], prefix)
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return ConfigError(first + more)


# --------------------------------------------------------------------------- numbers
def _numbers(value: Any, path: str) -> Iterator[tuple[str, float]]:
    """Every number (bools excluded) in a document, with its dotted path."""
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield path, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            name = key_text(str(key))
            yield from _numbers(item, f"{path}.{name}" if path else name)
    elif isinstance(value, list | tuple):
        for k, item in enumerate(value):
            yield from _numbers(item, f"{path}[{k}]")


def check_finite(data: Any, prefix: str = "") -> None:
    """Raise :class:`ConfigError` at the first ``inf`` or ``nan`` anywhere in ``data``.

    TOML writes them as ``inf`` and ``nan``; no field of a config means them, and one
    would reach the analysis or the engine as a silent NaN. This covers every table,
    including the controller's gains (any controller's ``Params``) and the ``[[vehicles]]``
    overrides, whose models are not :class:`Section`.
    """
    for path, x in _numbers(data, prefix):
        if isinstance(x, float) and not math.isfinite(x):
            raise ConfigError(f"{path}: must be finite, got {x!r}")


def _check_gain_magnitudes(gains: BaseModel, prefix: str) -> None:
    """Every number of a controller's parameters: finite, magnitude <= bounds.GAIN_MAX."""
    for name in type(gains).model_fields:
        for path, x in _numbers(getattr(gains, name), f"{prefix}.{name}"):
            if not math.isfinite(x):
                raise ConfigError(f"{path}: must be finite, got {x!r}")
            if abs(x) > lim.GAIN_MAX:
                raise ConfigError(
                    f"{path}: must be within ±{lim.GAIN_MAX:g} (a controller parameter"
                    f" in SI units), got {x!r}"
                )


# --------------------------------------------------------------------------- loading
def _gains(cls: Any, data: Mapping[str, Any], prefix: str) -> BaseModel:
    try:
        gains: BaseModel = cls.Params.model_validate(dict(data))
    except ValidationError as exc:
        raise _validation(exc, prefix) from None
    _check_gain_magnitudes(gains, prefix)
    return gains


def parse(data: Mapping[str, Any], source: Path | None = None) -> Config:
    """Validate a config document (the dict TOML gives) into a :class:`Config`."""
    check_finite(data)
    try:
        raw = RawConfig.model_validate(dict(data))
    except ValidationError as exc:
        raise _validation(exc) from None
    base_dir = source.parent if source is not None else None
    topology = raw.platoon.build()
    n = raw.platoon.vehicles

    ctrl_cls = registry.lookup(raw.controller.kind, base_dir)
    extra = dict(raw.controller.model_extra or {})
    base_gains = _gains(ctrl_cls, extra, "controller")
    fb_cls = registry.lookup(raw.fallback.kind, base_dir, field="fallback.kind")
    fb_gains = _gains(fb_cls, dict(raw.fallback.model_extra or {}), "fallback")

    overrides: dict[int, tuple[int, VehicleOverride]] = {}
    for k, entry in enumerate(raw.vehicles):
        where = f"vehicles[{k}].index"
        if entry.index >= n:
            raise ConfigError(f"{where}: must be < platoon.vehicles ({n}), got {entry.index}")
        if entry.index in overrides:
            raise ConfigError(f"{where}: vehicle {entry.index} is given twice")
        overrides[entry.index] = (k, entry)

    vehicles = []
    for i in range(n):
        k, ov = overrides.get(i, (-1, None))
        gains = base_gains
        if ov is not None and ov.model_extra:
            gains = _gains(ctrl_cls, {**extra, **ov.model_extra}, f"vehicles[{k}]")
        vehicles.append(
            VehicleParams(
                index=i,
                tau=ov.tau if ov is not None and ov.tau is not None else raw.vehicle.tau,
                length=ov.length
                if ov is not None and ov.length is not None
                else raw.vehicle.length,
                headway=ov.headway
                if ov is not None and ov.headway is not None
                else raw.spacing.headway,
                standstill=ov.standstill
                if ov is not None and ov.standstill is not None
                else raw.spacing.standstill,
                gains=gains,
                accel_limits=raw.vehicle.accel_limits,
                max_speed=raw.vehicle.max_speed,
                allow_reverse=raw.vehicle.allow_reverse,
            )
        )

    _check_rates(raw)
    _check_links(raw, topology)
    _check_initial(raw)
    for k, seg in enumerate(raw.leader.segments):
        if isinstance(seg, TrajectorySegment):
            path = Path(seg.file)
            if not path.is_absolute() and base_dir is not None:
                path = base_dir / path
            if not path.is_file():
                raise ConfigError(f"leader.segments[{k}].file: no such file {str(path)!r}")
    return Config(
        raw=raw,
        topology=topology,
        vehicles=tuple(vehicles),
        controller_cls=ctrl_cls,
        fallback_cls=fb_cls,
        fallback_gains=fb_gains,
        source=source,
    )


def _check_rates(raw: RawConfig) -> None:
    limit = 1.0 / raw.sim.dt
    rates = {
        "controller.rate": raw.controller.rate,
        "lowlevel.rate": raw.lowlevel.rate if raw.controller.rate is not None else None,
        "comms.rate": raw.comms.rate,
    }
    rates.update({f"comms.links[{k}].rate": ln.rate for k, ln in enumerate(raw.comms.links)})
    for name, rate in rates.items():
        if rate is not None and rate > limit * (1 + 1e-9):
            raise ConfigError(f"{name}: must be <= 1/sim.dt ({limit:g} Hz), got {rate:g}")
    if raw.controller.rate is not None and raw.controller.rate > raw.lowlevel.rate:
        raise ConfigError(
            f"controller.rate: must be <= lowlevel.rate ({raw.lowlevel.rate:g} Hz),"
            f" got {raw.controller.rate:g}"
        )


def _check_links(raw: RawConfig, topology: topo.Topology) -> None:
    links = set(topology.links())
    for k, link in enumerate(raw.comms.links):
        if (link.sender, link.receiver) not in links:
            raise ConfigError(
                f"comms.links[{k}]: {link.sender} -> {link.receiver} is not a link of the topology"
            )


def _check_initial(raw: RawConfig) -> None:
    init = raw.sim.initial
    if init is None:
        return
    n = raw.platoon.vehicles
    for name in ("positions", "speeds"):
        values = getattr(init, name)
        if values is None:
            continue
        if len(values) != n:
            raise ConfigError(f"sim.initial.{name}: needs {n} values, got {len(values)}")
        if not all(math.isfinite(x) for x in values):
            raise ConfigError(f"sim.initial.{name}: values must be finite")
    if init.positions is not None:
        p = init.positions
        for i in range(1, n):
            if p[i] >= p[i - 1]:
                raise ConfigError(
                    f"sim.initial.positions: vehicle {i} must be behind vehicle {i - 1}"
                    f" ({p[i]} >= {p[i - 1]})"
                )


def loads(text: str, source: Path | None = None) -> Config:
    """Parse TOML text into a :class:`Config`."""
    where = f"{source}: " if source is not None else ""
    if not text.strip():
        raise ConfigError(f"{where}the config is empty")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{where}not valid TOML: {exc}") from None
    return parse(data, source=source)


def load_config(path: str | Path) -> Config:
    """Read and validate a TOML config file."""
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a config file (give a .toml file)")
    if not p.exists():
        raise ConfigError(f"{p}: no such config file")
    if not p.is_file():
        raise ConfigError(f"{p}: not a regular file")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{p}: not UTF-8 text (byte {exc.object[exc.start]:#04x} at offset {exc.start})"
        ) from None
    except OSError as exc:
        raise ConfigError(f"{p}: cannot read: {exc.strerror or exc}") from None
    return loads(text, source=p.resolve())
