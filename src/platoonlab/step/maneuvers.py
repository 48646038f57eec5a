"""The maneuver agents' side of a step, once for every engine that runs the step pipeline.

At each controller tick, before :func:`platoonlab.step.pipeline.control_step`, an engine
(:mod:`platoonlab.sim.stepped`, :mod:`platoonlab.sumo.agents`) builds each follower's
:class:`~platoonlab.maneuver.agent.Observation` from what the vehicle holds
(:func:`observation`), ticks its agent, and writes what the agent decided into the step
state (:func:`apply`): the slot weights ``w[i]`` and extra gaps ``e[i]`` of the law's
effective arrays, the link mask ``l_on`` of the links into ``i``, the command override
``u_ovr[i]``, ``no_apred[i]`` and the slot whose broadcast the safety supervisor uses,
``sup_src[i]`` (the nearest slot ahead still in the platoon). The runtime's vehicle does
the same from its own I/O (:meth:`platoonlab.runtime.supervisor.Supervisor.steer`).
"""

from __future__ import annotations

from typing import Any

from platoonlab.maneuver.agent import Observation, VehicleAgent


def observation(
    st: Any, link_src: Any, first: int, last: int, t: float, p_i: float, v_i: float, gap: float
) -> Observation:
    """Follower's observation at ``t``: own position ``p_i`` [m] and measured speed ``v_i``
    [m/s], its range reading ``gap`` [m] and the newest state it holds from each sender of
    its links ``first:last`` (position, speed, age [s])."""
    held_p: dict[int, float] = {}
    held_v: dict[int, float] = {}
    held_age: dict[int, float] = {}
    for lk in range(first, last):
        j = int(link_src[lk])
        held_p[j] = float(st.rx[lk, 0])
        held_v[j] = float(st.rx[lk, 1])
        held_age[j] = max(t - float(st.rx_ts[lk]), 0.0)
    return Observation(t, p_i, v_i, gap, held_p, held_v, held_age)


def apply(agent: VehicleAgent, st: Any, i: int, link_src: Any, first: int, last: int) -> None:
    """What follower ``i``'s ``agent`` decided, into the step state ``st``."""
    st.w[i, :] = agent.weights
    st.e[i, :] = agent.extra
    for lk in range(first, last):
        st.l_on[lk] = bool(agent.listens[int(link_src[lk])])
    st.u_ovr[i] = agent.override
    st.no_apred[i] = not agent.trust_pred_accel
    ahead = agent.ahead
    st.sup_src[i] = -1 if ahead is None else ahead
