"""``[experiment]``: where the signals of a recorded run are (``compare``, ``identify``).

Owned by :mod:`platoonlab.experiment`, which imports it from here. Units: the messages'
(m, m/s, m/s^2), s, Hz.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from platoonlab.config.base import ClockOffset, Distance, Rate, Section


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
