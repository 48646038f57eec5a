"""One typed, validated configuration for analysis, simulation and the runtime.

A platoon is described once in TOML and validated once, here, into frozen objects.
Unknown keys are rejected; every error names the dotted path of the field, the value and
the rule (``controller.kp: must be > 0, got -0.1``) and is raised as :class:`ConfigError`.

Units are SI throughout: m, s, m/s, m/s^2, Hz, rad/s.

Modules:

- :mod:`~.base` -- :class:`Section` (strict, frozen, unknown keys rejected, finite),
  :class:`OpenSection`, and the bounded quantities (``Tau``, ``Rate``, ...);
- :mod:`~.errors` -- the public error formatter :func:`format_validation`;
- :mod:`~.numbers` -- no ``inf``/``nan`` anywhere, bounded gains;
- one module per table: :mod:`~.platoon` (``[platoon]``, ``[spacing]``), :mod:`~.vehicle`
  (``[vehicle]``, ``[sensors]``, ``[lowlevel]``, ``[[vehicles]]``), :mod:`~.controller`,
  :mod:`~.comms`, :mod:`~.leader`, :mod:`~.sim`, :mod:`~.safety`,
  :mod:`~.faults`, and the subsystems' tables
  :mod:`~.experiment`, :mod:`~.runtime`, :mod:`~.sumo`, :mod:`~.ros1`;
- :mod:`~.model` -- :class:`RawConfig` (the document) and :class:`Config` (resolved);
- :mod:`~.loading` -- :func:`parse`, :func:`loads`, :func:`load_config`, :func:`read_document`;
- :mod:`~.summary` -- what a config describes, in one paragraph (``platoonlab check``).

The dependency rule (tested in ``tests/config/test_imports.py``): this package is at the
bottom of the stack. Its modules import the standard library, pydantic and the core modules
``platoonlab.{bounds, topology, control.registry, errors, redact}`` only, never a subsystem
(``ros1``, ``sumo``, ``runtime``, ``sim``, ``experiment``, ``gcs``, ``sweep``, ``io``,
``analysis``, ``comms``, ``plot``, ``commands``). A subsystem owns its table as the module
named after it here (``config/ros1.py`` for ``[ros1]``): the schema only, importable without
the subsystem's extras (no rospy, SUMO or Zenoh), so that every config validates anywhere.
The subsystem imports its table from here and adds the behaviour: resolving it
(:func:`platoonlab.ros1.settings.robot`, :func:`platoonlab.sumo.options.sumo_options`) and
reporting its own errors with :func:`format_validation`. Nothing outside this package
imports a private name of it.
"""

from platoonlab.config.base import (
    Accel,
    ClockOffset,
    Delay,
    Distance,
    Headway,
    NonNegAccel,
    NonNegSpeed,
    Offset,
    Omega,
    OpenSection,
    Phase,
    PosAccel,
    PosDelay,
    PosDistance,
    Position,
    PosSpeed,
    PosTime,
    Probability,
    Rate,
    Section,
    Speed,
    Tau,
    Time,
    Wall,
)
from platoonlab.config.comms import (
    JITTER_KINDS,
    JITTER_SCHEMAS,
    LOSS_SCHEMAS,
    CommsSection,
    DistanceLoss,
    ExponentialJitter,
    GilbertElliott,
    Jitter,
    JitterSection,
    LinkSection,
    LossParams,
    NormalJitter,
    UniformJitter,
)
from platoonlab.config.controller import ControllerSection, FallbackSection
from platoonlab.config.errors import format_error, format_location, format_validation, key_text
from platoonlab.config.experiment import ExperimentSection, SignalSection, V2VSection
from platoonlab.config.faults import FAULT_KINDS, FaultSection, GapCheckSection
from platoonlab.config.leader import (
    SEGMENT_KINDS,
    BrakeToStopSegment,
    HalfSineSegment,
    LeaderSection,
    LeaderSegment,
    RampSegment,
    Segment,
    SineSegment,
    StepSegment,
    TrajectorySegment,
)
from platoonlab.config.loading import load_config, loads, parse, read_document
from platoonlab.config.model import OPTIONAL_TABLES, Config, RawConfig, VehicleParams, set_path
from platoonlab.config.numbers import check_finite, check_gain_magnitudes, numbers_in
from platoonlab.config.platoon import PlatoonSection, SpacingSection
from platoonlab.config.ros1 import RobotOverride, Ros1Section
from platoonlab.config.runtime import RuntimeSection
from platoonlab.config.safety import SafetySection
from platoonlab.config.sim import InitialSection, SimSection
from platoonlab.config.sumo import SumoCutIn, SumoHumans, SumoSection
from platoonlab.config.vehicle import (
    LowlevelSection,
    SensorsSection,
    VehicleOverride,
    VehicleSection,
)

__all__ = [
    "FAULT_KINDS",
    "JITTER_KINDS",
    "JITTER_SCHEMAS",
    "LOSS_SCHEMAS",
    "OPTIONAL_TABLES",
    "SEGMENT_KINDS",
    "Accel",
    "BrakeToStopSegment",
    "ClockOffset",
    "CommsSection",
    "Config",
    "ControllerSection",
    "Delay",
    "Distance",
    "DistanceLoss",
    "ExperimentSection",
    "ExponentialJitter",
    "FallbackSection",
    "FaultSection",
    "GapCheckSection",
    "GilbertElliott",
    "HalfSineSegment",
    "Headway",
    "InitialSection",
    "Jitter",
    "JitterSection",
    "LeaderSection",
    "LeaderSegment",
    "LinkSection",
    "LossParams",
    "LowlevelSection",
    "NonNegAccel",
    "NonNegSpeed",
    "NormalJitter",
    "Offset",
    "Omega",
    "OpenSection",
    "Phase",
    "PlatoonSection",
    "PosAccel",
    "PosDelay",
    "PosDistance",
    "PosSpeed",
    "PosTime",
    "Position",
    "Probability",
    "RampSegment",
    "Rate",
    "RawConfig",
    "RobotOverride",
    "Ros1Section",
    "RuntimeSection",
    "SafetySection",
    "Section",
    "Segment",
    "SensorsSection",
    "SignalSection",
    "SimSection",
    "SineSegment",
    "SpacingSection",
    "Speed",
    "StepSegment",
    "SumoCutIn",
    "SumoHumans",
    "SumoSection",
    "Tau",
    "Time",
    "TrajectorySegment",
    "UniformJitter",
    "V2VSection",
    "VehicleOverride",
    "VehicleParams",
    "VehicleSection",
    "Wall",
    "check_finite",
    "check_gain_magnitudes",
    "format_error",
    "format_location",
    "format_validation",
    "key_text",
    "load_config",
    "loads",
    "numbers_in",
    "parse",
    "read_document",
    "set_path",
]
