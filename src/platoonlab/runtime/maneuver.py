"""A vehicle process's side of the maneuvers: its :class:`~platoonlab.maneuver.agent.
VehicleAgent`, the protocol's messages over the bus, and their validation.

Messages travel on ``vehicle/<i>/maneuver`` (``platoonlab_msgs/msg/Maneuver``, signed and
checked by the bus like every topic, reliable Zenoh QoS). A vehicle subscribes to every
other platoon vehicle's topic; what arrives is *held* until ``t + Δ`` (the send's platform
time plus the comms delay, as in every engine) and handed to the agent at the next
controller tick. A message is dropped, counted (:attr:`ManeuverNode.dropped`) and leaves
an event when

- ``sender``: its ``sender`` field is not the platoon vehicle whose key signed it;
- ``slot``: no such maneuver, a kind that is not that maneuver's, a code the protocol does
  not have, a receiver that is no vehicle, or a code the sender's slot never sends (the
  leader coordinates; the maneuver's slot requests and reports; a rear vehicle reports
  GAP_OPEN/GAP_CLOSED of a join or leave);
- ``value``: a non-finite time, an infinite value, or a CUT_IN_DETECTED without a finite
  range (NaN means "no value" for every other code).

Pure of I/O but for :meth:`ManeuverNode.send` (the bus).
"""

from __future__ import annotations

import collections
import math
import threading
from collections.abc import Callable, Mapping
from typing import Any

from platoonlab.io import msgs
from platoonlab.maneuver.agent import Observation, VehicleAgent
from platoonlab.maneuver.plan import ManeuverPlan
from platoonlab.maneuver.protocol import ALL, COORDINATOR, Code, ManeuverMessage
from platoonlab.runtime import keys
from platoonlab.runtime.bus import Bus, Received

FROM_COORDINATOR = frozenset({Code.JOIN_ACCEPT, Code.MERGE, Code.LEAVE_ACCEPT, Code.DONE})
"""Codes only the leader sends."""
FROM_SLOT = frozenset(
    {
        Code.JOIN_REQUEST,
        Code.IN_POSITION,
        Code.MERGED,
        Code.LEAVE_REQUEST,
        Code.LEFT,
        Code.CUT_IN_DETECTED,
        Code.CUT_OUT_DETECTED,
    }
)
"""Codes only the maneuver's own slot sends."""
FROM_REAR = frozenset({Code.GAP_OPEN, Code.GAP_CLOSED})
"""Codes of the vehicle behind the gap (the follower itself in a cut-in)."""
DROP_REASONS = ("sender", "slot", "value")
MAX_HELD = 1024
"""Messages held for delivery at most (a flood beyond is dropped as ``slot``)."""


def kind_code(kind: str) -> int:
    """``Maneuver.KIND_*`` of a ``[[maneuvers]] kind``."""
    return msgs.constant("Maneuver", f"KIND_{kind.upper()}")


def problem(  # noqa: PLR0911 (one return per rule reads best)
    plan: ManeuverPlan, key_sender: int | None, m: Any
) -> tuple[str, str] | None:
    """Why a received ``Maneuver`` message ``m`` (signed by vehicle ``key_sender``) is
    refused: ``(reason, text)`` with reason in :data:`DROP_REASONS`; None when it is fine."""
    sender = int(m.sender)
    if key_sender is None or not 0 <= key_sender < plan.n or sender != key_sender:
        return "sender", f"sender {sender} on the topic of {key_sender}"
    k = int(m.maneuver)
    if not 0 <= k < len(plan.maneuvers):
        return "slot", f"no maneuvers[{k}]"
    man = plan.maneuvers[k]
    if int(m.kind) != kind_code(man.kind):
        return "slot", f"kind {int(m.kind)} is not maneuvers[{k}]'s ({man.kind})"
    try:
        code = Code(int(m.code))
    except ValueError:
        return "slot", f"no code {int(m.code)}"
    receiver = int(m.receiver)
    if receiver != ALL and not 0 <= receiver < plan.n:
        return "slot", f"receiver {receiver} is no vehicle"
    slot = man.vehicle
    allowed = (
        sender == COORDINATOR
        if code in FROM_COORDINATOR
        else sender == slot
        if code in FROM_SLOT
        else (sender == slot if man.kind == "cut_in" else sender > slot)
    )
    if not allowed:
        return "slot", f"{code.label} from vehicle {sender} in maneuvers[{k}] ({man.kind} {slot})"
    t, value = float(m.t), float(m.value)
    if not math.isfinite(t) or math.isinf(value):
        return "value", f"t = {t}, value = {value}"
    if code == Code.CUT_IN_DETECTED and not math.isfinite(value):
        return "value", f"{code.label} without a finite range ({value})"
    return None


class ManeuverNode:
    """Vehicle ``index``'s agent and its messages (see the module docstring)."""

    def __init__(
        self,
        plan: ManeuverPlan,
        index: int,
        bus: Bus,
        platoon: str,
        event: Callable[[dict[str, Any]], None],
    ) -> None:
        self.plan = plan
        self.i = index
        self.bus = bus
        self.key = keys.vehicle(platoon, index, keys.MANEUVER)
        self.agent = VehicleAgent(plan, index)
        self.delay = plan.delay
        self.event = event
        self.dropped = dict.fromkeys(DROP_REASONS, 0)
        self._arrived: collections.deque[Received] = collections.deque(maxlen=MAX_HELD)
        self._held: list[ManeuverMessage] = []
        self._lock = threading.Lock()
        bus.declare(self.key)  # its routes are up before the first request
        for j in range(plan.n):
            if j != index:
                bus.subscribe(keys.vehicle(platoon, j, keys.MANEUVER), self._arrived.append)

    def drain(self) -> None:
        """Check what arrived; hold the valid messages for this vehicle."""
        while self._arrived:
            rec = self._arrived.popleft()
            why = problem(self.plan, rec.vehicle, rec.msg)
            if why is not None:
                reason, text = why
                self.dropped[reason] += 1
                self.event({"maneuver_dropped": reason, "why": text, "rx_ns": rec.rx_ns})
                continue
            m = rec.msg
            msg = ManeuverMessage(
                float(m.t), int(m.maneuver), Code(int(m.code)), int(m.sender), int(m.receiver),
                float(m.value),
            )  # fmt: skip
            if not msg.to(self.i):
                continue
            if len(self._held) >= MAX_HELD:
                self.dropped["slot"] += 1
                continue
            self._held.append(msg)

    def tick(self, obs: Observation) -> list[ManeuverMessage]:
        """The agent's tick at ``obs.t`` with the messages due (sent at least Δ before);
        what it sends goes out on the bus at once (and into events)."""
        self.drain()
        due = [m for m in self._held if m.t + self.delay <= obs.t + 1e-9]
        self._held = [m for m in self._held if m.t + self.delay > obs.t + 1e-9]
        for m in due:
            self.event(self._record(m, "rx"))
        out = self.agent.tick(obs, due)
        for m in out:
            self.send(m)
            self.event(self._record(m, "tx"))
        return out

    def send(self, m: ManeuverMessage) -> None:
        """One message out on ``vehicle/<i>/maneuver``."""
        self.bus.send(
            self.key,
            "Maneuver",
            t=m.t,
            maneuver=m.maneuver,
            kind=kind_code(self.plan.maneuvers[m.maneuver].kind),
            code=int(m.code),
            sender=m.sender,
            receiver=m.receiver,
            value=m.value,
        )

    def _record(self, m: ManeuverMessage, way: str) -> dict[str, Any]:
        return {"message": way, **m.event(self.plan.maneuvers[m.maneuver].kind)}


def observation(
    t: float, p: float, v: float, gap: float, held: Mapping[int, tuple[float, float, float]]
) -> Observation:
    """The agent's observation at platform time ``t`` [s]: the own fused ``p`` [m] and ``v``
    [m/s], the raw range ``gap`` [m], and ``held[j] = (t_j, p_j, v_j)``, the newest beacon
    delivered from each neighbour ``j``."""
    return Observation(
        t=t,
        p=p,
        v=v,
        gap=gap,
        held_p={j: x[1] for j, x in held.items()},
        held_v={j: x[2] for j, x in held.items()},
        held_age={j: max(0.0, t - x[0]) for j, x in held.items()},
    )
