"""One vehicle step for every engine: the compiled stages of a follower's step.

The SUMO co-simulation (:mod:`platoonlab.sumo.engine`) runs steps 1-4 of
:mod:`~platoonlab.step.pipeline` as they are; the runtime's vehicle process
(:mod:`platoonlab.runtime.supervisor`) runs its view, law, fallback and leader stages; the
native kernel (:mod:`platoonlab.sim.kernel`) calls the scalar stages and writes the array
stages out over arrays hoisted once per run (see its docstring for the measured reason), and
``tests/sim/test_pipeline.py`` holds it to the pipeline to the last bit:

- :mod:`~platoonlab.step.laws`: the law signature, and a law as a first-class function;
- :mod:`~platoonlab.step.stages`: the view a law gets (own state, held neighbour states,
  staleness), the choice between the law and the fallback, the leader's command, the
  controller and low-level ticks, the low-level limits, the recorded mode;
- :mod:`~platoonlab.step.pipeline`: steps 1-4 of one run (measure and store, communicate,
  the commands, the low-level loop) on a :class:`~platoonlab.step.pipeline.StepState`;
  step 5, the plant, is the engine's own (the exact ZOH step, SUMO, or the vehicle);
- :mod:`~platoonlab.step.views`: array views without reference counting for the hot loop.

The lockstep batch kernel (:mod:`platoonlab.sim.lockstep`) is specialised further still,
held to the run-by-run kernel by bit-identical tests.
"""
