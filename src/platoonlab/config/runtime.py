"""``[runtime]``: the real-time platform (``platoonlab launch``): bus, clock, keys, GCS.

Owned by :mod:`platoonlab.runtime` and :mod:`platoonlab.gcs`, which import it from here.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import Field, model_validator

from platoonlab import bounds as lim
from platoonlab.config.base import PosAccel, PosDelay, PosDistance, Rate, Section, Wall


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
    truth_rate: Rate = Field(
        default=10.0,
        description="rate at which a simulated vehicle publishes its ground truth [Hz, platform"
        " time]; the follower's simulated range sensor extrapolates it in between",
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

    @model_validator(mode="after")
    def _check_truth(self) -> RuntimeSection:
        period = 1.0 / self.truth_rate
        if period >= self.gap_timeout:
            raise ValueError(
                f"truth_rate: its period ({period:g} s) must be shorter than gap_timeout"
                f" ({self.gap_timeout:g} s), or the simulated range sensor loses the gap"
                " between two samples"
            )
        return self
