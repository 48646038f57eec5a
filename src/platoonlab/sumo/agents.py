"""The platoon's maneuver agents in a co-simulation: ticks, messages, the step's inputs.

At every controller tick (the pipeline's own clock, :func:`platoonlab.step.stages.due`),
before the step, each slot's :class:`~platoonlab.maneuver.agent.VehicleAgent` gets its
:class:`~platoonlab.maneuver.agent.Observation` (own position and measured speed, its
range sensor with the law's own noise draw, the broadcasts its links hold) and the
messages delivered to it: those sent at least Δ earlier (reliable,
:mod:`platoonlab.maneuver.protocol`). What the agents then hold goes into the
:class:`~platoonlab.step.pipeline.StepState` the step reads: ``w[i, :]``, ``e[i, :]``, the
mask ``l_on`` of the links into ``i``, the override ``u_ovr[i]`` and ``no_apred[i]``; their
lanes go to SUMO (:mod:`platoonlab.sumo.scene`). Every message sent is a
``maneuver_events`` record. This is what the native maneuver engine does at a tick
(:mod:`platoonlab.sim.stepped`), on SUMO's state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab import sensors
from platoonlab.maneuver.agent import VehicleAgent
from platoonlab.maneuver.plan import ManeuverPlan
from platoonlab.maneuver.protocol import ManeuverMessage
from platoonlab.step import maneuvers as glue
from platoonlab.step import stages
from platoonlab.step.pipeline import NEXT_CTRL, StepState

F = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]


class Agents:
    """Slot agents of ``plan`` on the kernel plan ``kp`` (its links, clock and sensors)."""

    def __init__(self, plan: ManeuverPlan, kp: Any) -> None:
        self.plan = plan
        self.kp = kp
        self.n = plan.n
        self.agents = [VehicleAgent(plan, i) for i in range(plan.n)]
        self._pending: list[list[ManeuverMessage]] = [[] for _ in range(plan.n)]
        self.events: list[dict[str, Any]] = []
        self.lanes: I64 = np.array(plan.lanes0, dtype=np.int64)

    def before_step(self, k: int, p: F, gap: F, st: StepState) -> None:
        """At step ``k``: if it is a controller tick, tick every agent and write their
        outputs into ``st`` (``p, gap`` (N,) the true positions and ranges; the own speed
        is the one measured at the last step, ``st.mv``, as in the native engine)."""
        kp, dt = self.kp, self.kp.dt
        t = k * dt
        period = kp.ctrl_period[0]
        if not (period == 0.0 or t >= st.clock[NEXT_CTRL] - stages.EPS * dt):
            return
        seed = kp.seeds[0]
        bias, std = kp.sensors[0, sensors.GAP], kp.sensors[0, sensors.GAP + 1]
        sent: list[ManeuverMessage] = []
        for i, agent in enumerate(self.agents):
            first, last = kp.rx_start[i], kp.rx_start[i + 1]
            gap_m = sensors.noisy(float(gap[i]), bias, std, sensors.GAP, seed, i, k)
            obs = glue.observation(
                st, kp.link_src, first, last, t, float(p[i]), float(st.mv[i]), float(gap_m)
            )
            due = [m for m in self._pending[i] if m.t + self.plan.delay <= t + stages.EPS * dt]
            self._pending[i] = [m for m in self._pending[i] if m not in due]
            sent.extend(agent.tick(obs, due))
            glue.apply(agent, st, i, kp.link_src, first, last)
            self.lanes[i] = agent.lane
        for msg in sent:
            kind = self.plan.maneuvers[msg.maneuver].kind
            self.events.append(msg.event(kind))
            for r in range(self.n):
                if msg.to(r):
                    self._pending[r].append(msg)
