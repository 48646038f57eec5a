"""One vehicle step for every engine: the compiled stages of a follower's step.

The native kernel (:mod:`platoonlab.sim.kernel`), the SUMO co-simulation
(:mod:`platoonlab.sumo.control`) and the runtime's vehicle process
(:mod:`platoonlab.runtime.supervisor`) all run these functions, so the analysed, simulated
and deployed systems share one implementation of each stage, not only of the control law:

- :mod:`~platoonlab.step.laws`: the law signature, and a law as a first-class function;
- :mod:`~platoonlab.step.stages`: the view a law gets (own state, held neighbour states,
  staleness), the choice between the law and the fallback, the leader's command, the
  controller and low-level ticks, the low-level limits, the recorded mode;
- :mod:`~platoonlab.step.pipeline`: steps 1-4 of one run (measure and store, communicate,
  the commands, the low-level loop) on a :class:`~platoonlab.step.pipeline.StepState`;
  step 5, the plant, is the engine's own (the exact ZOH step, SUMO, or the vehicle);
- :mod:`~platoonlab.step.views`: array views without reference counting for the hot loop.

The lockstep batch kernel (:mod:`platoonlab.sim.lockstep`) stays the one deliberately
specialised copy, held to the run-by-run kernel by bit-identical tests.
"""
