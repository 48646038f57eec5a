"""The vehicle agent: one slot's side of the maneuver protocol, the same in every engine.

An engine builds a :class:`VehicleAgent` per slot and calls :meth:`VehicleAgent.tick` at
each controller tick, before the law, with the vehicle's :class:`Observation` and the
messages delivered to it (sent at least Δ earlier, :mod:`platoonlab.maneuver.protocol`). It
then applies what the agent holds: the lane, the slot weights ``w[i, :]`` and extra gaps
``e[i, :]`` of the law's effective arrays, the links the vehicle listens to, the command
override and whether the predecessor's broadcast acceleration can be trusted
(:mod:`platoonlab.step.pipeline`).

Sequences (``m`` the maneuver's slot, ``R`` the nearest present slot behind it):

- join: at ``start`` m -> 0 JOIN_REQUEST; 0 -> all JOIN_ACCEPT; every vehicle ramps
  ``w[i, m]`` 0 -> 1 (R opens the gap); m, in lane 1, listens to its predecessors of the
  "after" sets and ramps ``e[m, m]`` from its actual offset to 0 (it holds the offset,
  matching the speed of the platoon, until the accept); R -> 0 GAP_OPEN once its ramp is
  done and its spacing error is within ``tolerance``; m -> 0 IN_POSITION after ``|spacing
  error| < tolerance`` for :data:`HOLD`; 0 -> all MERGE when both are in (no R at the
  tail); m changes lanes over ``lane_change`` (lane 0 at its end); m -> all MERGED and
  every vehicle switches to the "after" sets; 0 -> all DONE.
- leave: at ``start`` m -> 0 LEAVE_REQUEST; 0 -> all LEAVE_ACCEPT; m changes to lane 1
  over ``lane_change``, then commands ``accel``; m -> all LEFT; every vehicle drops the links
  from and to m and ramps ``w[i, m]`` 1 -> 0; R -> 0 GAP_CLOSED; 0 -> all DONE (at LEFT when
  there is no R).
- cut-in (follower F = ``vehicle``): F detects a range below its V2V gap less
  ``threshold`` on two consecutive ticks; F -> all CUT_IN_DETECTED (the range), stops
  trusting the predecessor's acceleration, and every vehicle ramps ``e[i, F]`` 0 -> E,
  ``E = length + d_F + h_F v`` (room for the intruder, at the receiver's speed at
  reception: the vehicles drive at the platoon's speed); F -> 0 GAP_OPEN when the ramp is
  done and its spacing error is within tolerance, and without ``stay`` 0 -> all DONE (the
  platoon re-formed around it); when the range is back for :data:`HOLD`, F -> all
  CUT_OUT_DETECTED, ``e`` ramps back to 0, F -> 0 GAP_CLOSED, 0 -> all DONE.

Ramps are bounded so the desired gap changes by at most ``rate`` [m/s]: ``dw/dt = rate /
(h_m v_i + d_m + L_m)`` with the vehicle's own speed, ``de/dt = +-rate``. The spacing
error a vehicle judges a gap by is its V2V one (:meth:`VehicleAgent.spacing_error`), on
the held broadcasts extrapolated to ``t`` with their speeds, as the law sees the platoon.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from platoonlab.maneuver.plan import ManeuverPlan
from platoonlab.maneuver.protocol import ALL, COORDINATOR, Code, ManeuverMessage

F = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]

HOLD = 1.0
"""[s] how long a condition must hold: in position before IN_POSITION, the range back
before CUT_OUT_DETECTED."""
DETECT_TICKS = 2
"""Consecutive controller ticks with the range below the V2V gap that make a cut-in."""
EMPTY: Mapping[int, float] = MappingProxyType({})


class Observation(NamedTuple):
    """What a vehicle knows at a controller tick."""

    t: float  # [s]
    p: float  # own position [m] (front bumper)
    v: float  # own speed [m/s]
    gap: float  # range sensor [m] (RANGE_MAX when nothing ahead, NaN when lost)
    held_p: Mapping[int, float]  # newest held broadcast position of each neighbour j [m]
    held_v: Mapping[int, float] = EMPTY  # its speed [m/s] (extrapolates held_p when given)
    held_age: Mapping[int, float] = EMPTY  # its age [s]

    def position(self, j: int) -> float | None:
        """Neighbour ``j``'s position at ``t``: the held one moved on at its held speed for
        its age, when both are known; None when nothing is held."""
        p = self.held_p.get(j)
        if p is None:
            return None
        return p + self.held_v.get(j, 0.0) * self.held_age.get(j, 0.0)


class _Ramp(NamedTuple):
    maneuver: int
    target: float


class VehicleAgent:
    """Slot ``index``'s maneuver state machines (see the module docstring)."""

    def __init__(self, plan: ManeuverPlan, index: int) -> None:
        self.plan = plan
        self.index = index
        n = plan.n
        self.present = {s for s in range(n) if plan.present0[s]}
        self.lane = plan.lanes0[index]
        self.weights: F = np.array([1.0 if p else 0.0 for p in plan.present0])
        self.weights[index] = 1.0
        self.extra: F = np.zeros(n)
        self.override = math.nan
        self._foreign_ahead = False  # a cut-in intruder between it and its predecessor
        self.phase = "platoon" if plan.present0[index] else "waiting"
        self.listens: B = np.zeros(n, dtype=np.bool_)
        self._w_ramps: dict[int, _Ramp] = {}
        self._e_ramps: dict[int, _Ramp] = {}
        self._last_t: float | None = None
        # the agent's roles: its own maneuver's state and the leader's bookkeeping
        self._own = plan.maneuver_of(index)
        self._state = "idle"
        self._since: float | None = None  # a condition holds since [s]
        self._until = math.inf  # a lane change ends at [s]
        self._below = 0  # consecutive ticks with the range below the V2V gap
        self._sent: set[tuple[int, Code]] = set()
        self._rear: dict[int, int | None] = {}  # the leader: R of each maneuver
        self._heard: dict[int, set[Code]] = {}  # the leader: codes heard per maneuver
        self._duty: dict[int, Code] = {}  # as R: what to report per maneuver, when settled
        self._listens_key: tuple[frozenset[int], int] | None = None
        self._refresh_listens()

    # ------------------------------------------------------------------ geometry
    def spacing_error(self, obs: Observation) -> float | None:
        """The own spacing error [m] to the nearest present slot ahead, in the agent's
        beliefs (``w, e``): ``p_j - p_i - Σ_{k=j+1..i} (w_k (h_k v_i + d_k) + e_k) - Σ_{k=j..i-1}
        w_k L_k``, on the held broadcast of ``j``; None when none ahead or nothing held."""
        i = self.index
        ahead = [j for j in self.present if j < i]
        if not ahead:
            return None
        j = max(ahead)
        pj = obs.position(j)
        if pj is None:
            return None
        plan, w, e = self.plan, self.weights, self.extra
        desired = sum(
            w[k] * (plan.headway[k] * obs.v + plan.standstill[k]) + e[k]
            for k in range(j + 1, i + 1)
        )
        desired += sum(w[k] * plan.length[k] for k in range(j, i))
        return float(pj - obs.p - desired)

    def v2v_gap(self, obs: Observation) -> float | None:
        """The gap to the nearest present slot ahead from its broadcast [m] (None: none)."""
        ahead = [j for j in self.present if j < self.index]
        if not ahead:
            return None
        j = max(ahead)
        pj = obs.position(j)
        return None if pj is None else pj - self.plan.length[j] - obs.p

    # ------------------------------------------------------------------ the tick
    def tick(self, obs: Observation, inbox: Sequence[ManeuverMessage]) -> list[ManeuverMessage]:
        """One controller tick at ``obs.t``: handle ``inbox``, advance the ramps and the own
        maneuver; returns the messages sent (to deliver after Δ)."""
        out: list[ManeuverMessage] = []
        dt = 0.0 if self._last_t is None else max(obs.t - self._last_t, 0.0)
        self._last_t = obs.t
        for msg in sorted(inbox, key=lambda m: (m.t, m.code)):
            self._handle(msg, obs, out)
        self._advance_ramps(obs, dt)
        for k, code in list(self._duty.items()):
            man = self.plan.maneuvers[k]
            if not self._ramping(man.vehicle) and self._settled(obs, man.tolerance):
                del self._duty[k]
                self._send(out, obs, k, code, COORDINATOR)
        if self._own is not None:
            role = ROLES[self.plan.maneuvers[self._own].kind]
            role(self, self._own, obs, out)
        self._refresh_listens()
        return out

    def _send(
        self,
        out: list[ManeuverMessage],
        obs: Observation,
        k: int,
        code: Code,
        receiver: int,
        value: float = math.nan,
    ) -> None:
        """Send once per maneuver and code; a broadcast is also handled by the sender."""
        if (k, code) in self._sent:
            return
        self._sent.add((k, code))
        msg = ManeuverMessage(obs.t, k, code, self.index, receiver, value)
        out.append(msg)
        if receiver == ALL:
            self._handle(msg, obs, out, own=True)

    # ------------------------------------------------------------------ messages
    def _handle(
        self,
        msg: ManeuverMessage,
        obs: Observation,
        out: list[ManeuverMessage],
        *,
        own: bool = False,
    ) -> None:
        k, code = msg.maneuver, msg.code
        man = self.plan.maneuvers[k]
        m = man.vehicle
        if self.index == COORDINATOR and not own:
            self._coordinate(msg, obs, out)
        if code == Code.JOIN_ACCEPT:
            if self.index != m:
                self._w_ramps[m] = _Ramp(k, 1.0)
                if self._rear_of(m) == self.index:
                    self._duty[k] = Code.GAP_OPEN
            else:
                self._state = "approach"
                self._e_ramps[m] = _Ramp(k, 0.0)
                self.phase = "approach"
        elif code == Code.MERGE and self.index == m:
            self._state = "merging"
            self._until = obs.t + man.lane_change
            self.phase = "merging"
        elif code == Code.MERGED:
            self.present.add(m)
        elif code == Code.LEAVE_ACCEPT and self.index == m:
            self._state = "lane_change"
            self._until = obs.t + man.lane_change
            self.phase = "leaving"
        elif code == Code.LEFT:
            self.present.discard(m)
            if self.index != m:
                self._w_ramps[m] = _Ramp(k, 0.0)
                if self._rear_of(m) == self.index:
                    self._duty[k] = Code.GAP_CLOSED
        elif code == Code.CUT_IN_DETECTED:
            room = man.length + self.plan.standstill[m] + self.plan.headway[m] * obs.v
            self._e_ramps[m] = _Ramp(k, room)
        elif code == Code.CUT_OUT_DETECTED:
            self._e_ramps[m] = _Ramp(k, 0.0)

    def _coordinate(
        self, msg: ManeuverMessage, obs: Observation, out: list[ManeuverMessage]
    ) -> None:
        """The leader's side: accept requests, merge when the gap is open and the joiner in
        position, say DONE."""
        k, code = msg.maneuver, msg.code
        man = self.plan.maneuvers[k]
        heard = self._heard.setdefault(k, set())
        heard.add(code)
        if code == Code.JOIN_REQUEST:
            self._rear[k] = self._rear_of(man.vehicle)
            self._send(out, obs, k, Code.JOIN_ACCEPT, ALL)
        elif code in (Code.GAP_OPEN, Code.IN_POSITION) and man.kind == "join":
            if Code.IN_POSITION in heard and (self._rear.get(k) is None or Code.GAP_OPEN in heard):
                self._send(out, obs, k, Code.MERGE, ALL)
        elif code == Code.MERGED:
            self._send(out, obs, k, Code.DONE, ALL)
        elif code == Code.LEAVE_REQUEST:
            self._send(out, obs, k, Code.LEAVE_ACCEPT, ALL)
        elif code == Code.LEFT:
            if self._rear_of(man.vehicle) is None:
                self._send(out, obs, k, Code.DONE, ALL)
        elif code == Code.GAP_CLOSED or (
            code == Code.GAP_OPEN and man.kind == "cut_in" and man.stay is None
        ):
            self._send(out, obs, k, Code.DONE, ALL)

    @property
    def trust_pred_accel(self) -> bool:
        """May the supervisor use the broadcast acceleration of :attr:`ahead`: not while a
        cut-in intruder is between them. (A joiner is in the lane Δ before its MERGED
        arrives; for that Δ the rear's supervisor still hears the slot ahead of the joiner,
        which drives at the joiner's speed: distrusting it instead made the barrier brake
        at -decel for those 0.04 s in examples/join_middle.toml with the supervisor on.)"""
        return not self._foreign_ahead

    @property
    def ahead(self) -> int | None:
        """The nearest slot ahead still in the platoon (whose broadcast the safety
        supervisor uses); None for the leader."""
        ahead = [j for j in self.present if j < self.index]
        return max(ahead) if ahead else None

    def _rear_of(self, m: int) -> int | None:
        behind = [s for s in self.present if s > m]
        return min(behind) if behind else None

    # ------------------------------------------------------------------ ramps
    def _advance_ramps(self, obs: Observation, dt: float) -> None:
        plan = self.plan
        for m, ramp in list(self._w_ramps.items()):
            rate = plan.maneuvers[ramp.maneuver].rate
            span = plan.headway[m] * max(obs.v, 0.0) + plan.standstill[m] + plan.length[m]
            self.weights[m] = _toward(self.weights[m], ramp.target, rate * dt / span)
            if self.weights[m] == ramp.target:
                del self._w_ramps[m]
        for m, ramp in list(self._e_ramps.items()):
            rate = plan.maneuvers[ramp.maneuver].rate
            self.extra[m] = _toward(self.extra[m], ramp.target, rate * dt)
            if self.extra[m] == ramp.target:
                del self._e_ramps[m]

    def _ramping(self, m: int) -> bool:
        return m in self._w_ramps or m in self._e_ramps

    def _settled(self, obs: Observation, tolerance: float) -> bool:
        err = self.spacing_error(obs)
        return err is not None and abs(err) < tolerance

    # ------------------------------------------------------------------ own maneuvers
    def _join(self, k: int, obs: Observation, out: list[ManeuverMessage]) -> None:
        man = self.plan.maneuvers[k]
        m = self.index
        if self._state in ("idle", "requested"):
            # hold the actual offset from the slot: the law matches the platoon's speed
            self.extra[m] = 0.0
            err = self.spacing_error(obs)
            if err is not None:
                self.extra[m] = err
            if self._state == "idle" and obs.t >= man.start:
                self._state = "requested"
                self.phase = "requested"
                self._send(out, obs, k, Code.JOIN_REQUEST, COORDINATOR)
        elif self._state == "approach":
            if not self._ramping(m) and self._settled(obs, man.tolerance):
                self._since = obs.t if self._since is None else self._since
                if obs.t - self._since >= HOLD - 1e-9:
                    self._state = "in_position"
                    self.phase = "in_position"
                    self._send(out, obs, k, Code.IN_POSITION, COORDINATOR)
            else:
                self._since = None
        elif self._state == "merging" and obs.t >= self._until - 1e-9:
            self._state = "merged"
            self.lane = 0
            self.phase = "platoon"
            self._send(out, obs, k, Code.MERGED, ALL)

    def _leave(self, k: int, obs: Observation, out: list[ManeuverMessage]) -> None:
        man = self.plan.maneuvers[k]
        if self._state == "idle" and obs.t >= man.start:
            self._state = "requested"
            self.phase = "requested"
            self._send(out, obs, k, Code.LEAVE_REQUEST, COORDINATOR)
        elif self._state == "lane_change" and obs.t >= self._until - 1e-9:
            self._state = "left"
            self.lane = 1
            self.override = man.accel
            self.phase = "left"
            self._send(out, obs, k, Code.LEFT, ALL)

    def _cut_in(self, k: int, obs: Observation, out: list[ManeuverMessage]) -> None:
        man = self.plan.maneuvers[k]
        f = self.index
        v2v = self.v2v_gap(obs)
        if v2v is None or math.isnan(obs.gap):
            return
        foreign = obs.gap < v2v - self.plan.threshold
        self._below = self._below + 1 if foreign else 0
        if self._state == "idle":
            if self._below >= DETECT_TICKS:
                self._state = "open"
                self.phase = "cut_in"
                self._foreign_ahead = True
                self._send(out, obs, k, Code.CUT_IN_DETECTED, ALL, obs.gap)
            return
        if self._state in ("open", "reformed"):
            if self._state == "open" and not self._ramping(f) and self._settled(obs, man.tolerance):
                self._state = "reformed"
                self._send(out, obs, k, Code.GAP_OPEN, COORDINATOR)
            if foreign:
                self._since = None
                return
            self._since = obs.t if self._since is None else self._since
            if obs.t - self._since >= HOLD - 1e-9:
                self._state = "close"
                self.phase = "cut_out"
                self._foreign_ahead = False
                self._send(out, obs, k, Code.CUT_OUT_DETECTED, ALL)
        elif self._state == "close" and not self._ramping(f) and self._settled(obs, man.tolerance):
            self._state = "closed"
            self.phase = "platoon"
            self._send(out, obs, k, Code.GAP_CLOSED, COORDINATOR)

    # ------------------------------------------------------------------ links
    def _refresh_listens(self) -> None:
        """``listens`` from the present slots and the own lane (recomputed on a change)."""
        key = (frozenset(self.present), self.lane)
        if key == self._listens_key:
            return
        self._listens_key = key
        i, plan = self.index, self.plan
        self.listens[:] = False
        if i == COORDINATOR or (self.lane == 1 and i in self.present):
            return
        if i in self.present:
            nbrs: tuple[int, ...] = plan.neighbors(frozenset(self.present))[i]
        elif self._own is not None and plan.maneuvers[self._own].kind == "join":
            after = plan.neighbors(frozenset(self.present | {i}))[i]
            nbrs = tuple(j for j in after if j < i)
        else:
            nbrs = ()
        for j in nbrs:
            self.listens[j] = True


Role = Callable[[VehicleAgent, int, Observation, list[ManeuverMessage]], None]
ROLES: dict[str, Role] = {
    "join": VehicleAgent._join,
    "leave": VehicleAgent._leave,
    "cut_in": VehicleAgent._cut_in,
}
"""The own maneuver's state machine by kind (the slot it names: joiner, leaver, follower)."""


def _toward(x: float, target: float, step: float) -> float:
    """``x`` moved towards ``target`` by at most ``step`` (>= 0), landing on it exactly."""
    if abs(target - x) <= step:
        return target
    return x + step if target > x else x - step
