"""The one interface the web server needs: a :class:`SnapshotSource`.

The server asks a source for the newest :class:`~platoonlab.gcs.snapshot.Snapshot` and hands
it the page's commands. Two sources exist: the live platoon (the runtime's GCS backend,
through :class:`~platoonlab.gcs.live.LiveSource`) and a recorded bag
(:class:`~platoonlab.gcs.replay.ReplaySource`). A source validates every command before it
acts: a bad one raises a :class:`~platoonlab.errors.PlatoonlabError` and changes nothing;
the server shows that one line on the page. :class:`~platoonlab.errors.InputError` is a
malformed command (HTTP 400), :class:`~platoonlab.errors.ConfigError` a well-formed one whose
values are refused (422: a gain that is not finite, out of range or destabilising).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

from platoonlab.errors import InputError
from platoonlab.gcs.snapshot import Snapshot

COMMANDS = (
    "start",
    "stop",
    "estop",
    "record_start",
    "record_stop",
    "set_gains",
    # replay only
    "pause",
    "resume",
    "speed",
    "seek",
)
"""Every command name the page may send; a source accepts the ones in its :attr:`commands`."""


@dataclass(frozen=True)
class Command:
    """One command from the page: ``name`` with its arguments, validated by :func:`parse`."""

    name: str
    target: int = -1  # vehicle index, -1 = every vehicle
    gains: Mapping[str, float] = field(default_factory=dict)  # set_gains
    value: float = math.nan  # speed [-] or seek position [s]


@runtime_checkable
class SnapshotSource(Protocol):
    """What the server needs from a platoon (live or replayed)."""

    @property
    def commands(self) -> frozenset[str]:
        """The command names this source accepts."""
        ...

    def snapshot(self) -> Snapshot:
        """The platoon now (cheap: called 10 times per second)."""
        ...

    def command(self, command: Command) -> str:
        """Carry out ``command`` and return one line for the page; raise if it is bad."""
        ...


def parse(data: Any) -> Command:
    """A :class:`Command` from the page's JSON body; :class:`InputError` naming the field."""
    if not isinstance(data, Mapping):
        raise InputError("command: expected a JSON object")
    unknown = set(data) - {"command", "target", "gains", "value"}
    if unknown:
        raise InputError(f"command: unknown field(s) {', '.join(sorted(unknown))}")
    name = data.get("command")
    if name not in COMMANDS:
        raise InputError(f"command: unknown command {name!r} (known: {', '.join(COMMANDS)})")
    target = data.get("target", -1)
    if isinstance(target, bool) or not isinstance(target, int) or target < -1:
        raise InputError(f"target: must be a vehicle index or -1, got {target!r}")
    gains = data.get("gains", {})
    if not isinstance(gains, Mapping):
        raise InputError("gains: expected an object of gain name -> number")
    parsed: dict[str, float] = {}
    for key, value in gains.items():  # non-finite ones are the source's to refuse (422)
        parsed[str(key)] = _number(f"gains.{key}", value, finite=False)
    if name == "set_gains" and not parsed:
        raise InputError("gains: set_gains needs at least one gain")
    raw_value = data.get("value")
    value = _number("value", raw_value) if raw_value is not None else math.nan
    return Command(name=name, target=target, gains=parsed, value=value)


def _number(where: str, value: Any, *, finite: bool = True) -> float:
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise InputError(f"{where}: not a number, got {value!r}") from None
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise InputError(f"{where}: not a number, got {value!r}")
    if finite and not math.isfinite(value):
        raise InputError(f"{where}: must be finite, got {value!r}")
    return float(value)


def refuse(source: str, command: Command) -> InputError:
    """The error for a command that ``source`` does not accept."""
    return InputError(f"{command.name}: not available {source}")
