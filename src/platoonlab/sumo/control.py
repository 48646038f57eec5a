"""Our side of the co-simulation: sensing, channels and controllers for one step.

SUMO moves the vehicles; at every step ``k`` (history slot ``k % ring``) the engine runs
steps 1-4 of the shared pipeline
(:func:`platoonlab.step.pipeline.control_step`: measure and store, communicate, leader
command and laws, low-level loop) on the state SUMO reports, the very code the native
kernel inlines. Step 5 (advance) is SUMO's.

Differences from the native engine, all due to the plant living in SUMO: the range sensor
is SUMO's (the nearest vehicle ahead on the lane, which may be an intruder, see
:mod:`platoonlab.sumo.traffic`), and ``u`` stored for the channels is the command sent, not
the one SUMO's engine model finally applied.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numba import typeof, types

from platoonlab.sim.kernel import KernelPlan
from platoonlab.step.laws import LAW_TYPE
from platoonlab.step.pipeline import StepState, control_step, fresh_state


def new_state(kp: KernelPlan, r: int = 0) -> StepState:
    """The state before step 0 of run ``r``."""
    state: StepState = fresh_state(kp, r)
    return state


def compiled_step(plan: KernelPlan, st: StepState) -> Any:
    """:func:`~platoonlab.step.pipeline.control_step` compiled for laws of the law *type*
    (:data:`platoonlab.step.laws.LAW_TYPE`) rather than for each law object, as the native
    engine does: one machine-code step for every controller, cached on disk across
    processes (compiling per law object would recompile in every process)."""
    vec = typeof(np.zeros(1))  # type: ignore[no-untyped-call]
    flags = typeof(np.zeros(1, dtype=np.bool_))  # type: ignore[no-untyped-call]
    sig = (
        LAW_TYPE, LAW_TYPE, typeof(plan), types.int64, types.int64, types.int64,  # type: ignore[no-untyped-call]
        vec, vec, vec, flags, vec, vec, typeof(st),  # type: ignore[no-untyped-call]
    )  # fmt: skip
    if sig not in control_step.overloads:
        control_step.compile(sig)
    return getattr(control_step.overloads[sig], "entry_point")  # noqa: B009
