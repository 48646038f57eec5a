"""What a maneuver run says about each maneuver: completed or not, when, and its messages.

Read from a :class:`~platoonlab.sim.result.SimulationResult`'s ``maneuver_events``; the
phases' stability verdicts are :mod:`platoonlab.maneuver.phases`'.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from platoonlab.maneuver.protocol import Code

if TYPE_CHECKING:
    from platoonlab.sim.result import SimulationResult


def outcome(result: SimulationResult) -> list[dict[str, Any]]:
    """Per ``[[maneuvers]]`` entry: ``{maneuver, kind, vehicle, start, done, done_t,
    messages}`` (``done_t`` [s] the leader's DONE, None when it never came)."""
    out = []
    for k, man in enumerate(result.config.maneuvers):
        events = [ev for ev in result.maneuver_events if ev["maneuver"] == k]
        done = [ev["t"] for ev in events if ev["code"] == Code.DONE.label]
        out.append(
            {
                "maneuver": k,
                "kind": man.kind,
                "vehicle": man.vehicle,
                "start": man.start,
                "done": bool(done),
                "done_t": done[0] if done else None,
                "messages": [f"{ev['t']:.2f} {ev['code']}" for ev in events],
            }
        )
    return out
