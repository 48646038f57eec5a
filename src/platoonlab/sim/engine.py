"""The simulation engine: configs in, trajectories and metrics out.

Model (eq. ``vehicel_model``): each vehicle ``tau a' + a = u``, advanced exactly under
zero-order hold over each step dt (:mod:`platoonlab.model.lag`), with its acceleration
limits, top speed and no-reverse rule (:mod:`platoonlab.model.limits`). Communication,
sensors and the leader profile are described in :mod:`platoonlab.comms`,
:mod:`platoonlab.sensors` and :mod:`platoonlab.scenario` (a leader given as an object
instead of segments: :mod:`platoonlab.sim.leader`); the step order in
:mod:`platoonlab.step.pipeline` (steps 1-4, shared with SUMO and the runtime) and
:mod:`platoonlab.sim.kernel` (step 5).

Two-rate control. With ``controller.rate`` unset (the default, the paper's theory) the law
runs every step and the low-level loop passes its command to the plant every step (with
the acceleration limits, and the jerk limit as a change of at most ``jerk_limit * dt`` per
step). With ``controller.rate = f_c`` the law runs at ``f_c`` and its command is held
(ZOH); a low-level loop at ``lowlevel.rate = f_l`` samples the held command, moves its
output towards it by at most ``jerk_limit / f_l`` per tick, clips it to
``vehicle.accel_limits`` and holds that output for the plant until its next tick, as the
motor controller of the experimental platform does. The leader's profile goes through the
same low-level loop.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from numba import typeof, types
from numba.core.errors import NumbaError

from platoonlab.config import Config
from platoonlab.errors import SimulationError
from platoonlab.sim import lockstep as ls
from platoonlab.sim.jitcache import ensure_compiled
from platoonlab.sim.kernel import METRICS, KernelOut, KernelPlan, compiled
from platoonlab.sim.leader import LeaderInput
from platoonlab.sim.plan import Structure, build
from platoonlab.step import gapcheck
from platoonlab.step.laws import LAW_SIGNATURE

F = npt.NDArray[np.float64]


@dataclass(frozen=True)
class BatchResult:
    """Results of :func:`run_batch` for R runs of N vehicles.

    ``metrics[r, i, m]`` holds metric ``METRICS[m]`` of vehicle ``i`` in run ``r`` (see
    :data:`platoonlab.sim.kernel.METRICS`; spacing-error metrics are 0 and min gap inf for
    the leader); ``samples[r]`` how many samples were simulated (fewer than ``T + 1`` when a
    collision stopped the run); ``collision_time[r]`` [s] and ``collision_vehicle[r]`` the
    first collision (NaN and -1 if none). ``t, p, v, a, u, mode`` are the trajectories,
    shape ``(R, T + 1, N)`` (``t``: ``(T + 1,)``), only when kept; ``du`` the safety
    supervisor's u_nominal - u held over each sample, kept with them when it is on;
    ``detections[r, i]`` the gap check's events of vehicle ``i`` (columns
    :data:`platoonlab.step.gapcheck.EVENTS`: when the radar, V2V were condemned and the safe
    stop began [s], NaN if never, and by which test), when it is on.
    """

    structure: Structure
    metrics: F
    samples: npt.NDArray[np.int64]
    collision_time: F
    collision_vehicle: npt.NDArray[np.int64]
    t: F
    p: F | None
    v: F | None
    a: F | None
    u: F | None
    mode: npt.NDArray[np.int8] | None
    du: F | None = None
    detections: F | None = None

    @property
    def metric_names(self) -> tuple[str, ...]:
        return METRICS

    def metric(self, name: str) -> F:
        """Metric ``name`` as an ``(R, N)`` array."""
        return self.metrics[:, :, METRICS.index(name)]

    @property
    def dt(self) -> float:
        return self.structure.dt

    def l2_spacing_error(self) -> F:
        """||e_i||_2 = sqrt(Σ e_i(t_k)^2 dt) per run and vehicle [m s^0.5]."""
        return np.sqrt(self.metric("sum_sq_spacing_error") * self.dt)


_HINTS = ("No implementation", "Cannot", "Unknown attribute", "Untyped global", "Invalid use")


def check_law(law: Any, field: str) -> None:
    """Compile ``law`` for :data:`~platoonlab.sim.kernel.LAW_SIGNATURE` or raise one clear
    :class:`SimulationError` naming ``field`` (a user controller's mistake, not ours)."""
    if not hasattr(law, "compile"):
        raise SimulationError(f"{field}: the controller's law must be a numba @njit function")
    args = LAW_SIGNATURE.args
    try:
        law.compile(args)
    except NumbaError as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
        hint = next((ln for ln in lines if ln.startswith(_HINTS)), lines[-1] if lines else "")
        raise SimulationError(
            f"{field}: the law does not compile for the law signature"
            f" (platoonlab.control.base.law_signature): {hint[:200]}"
        ) from None
    ret = law.overloads[args].signature.return_type
    if ret != types.float64:
        raise SimulationError(f"{field}: the law must return a float (u_i [m/s^2]), returns {ret}")


def run_plan(
    structure: Structure,
    plan: KernelPlan,
    keep: bool = True,
    *,
    specialise: bool = True,
    lockstep: bool | None = None,
) -> BatchResult:
    """Run prepared kernel arrays (see :func:`run_batch`).

    A batch of at least :data:`~platoonlab.sim.lockstep.MIN_RUNS` runs that fits the
    lockstep kernel (:func:`platoonlab.sim.lockstep.fits`) is stepped by it, blocks of runs
    at once; ``lockstep=True`` uses it for any batch that fits (else raises
    :class:`SimulationError`), ``lockstep=False`` never. ``specialise=False`` runs the
    generic kernel even for a law with a kernel of its own (the built-in linear law; see
    :func:`platoonlab.sim.kernel.compiled`). All give the same results to the last bit;
    the switches are for tests and benchmarks.
    """
    if plan.maneuvers:
        raise SimulationError(
            "maneuvers: the batch kernels do not run [[maneuvers]] (their vehicles change"
            " lanes and links); simulate() runs such a config in platoonlab.sim.stepped"
        )
    runs, n = plan.p_init.shape
    samples = plan.n_steps + 1 if keep else 1
    shape = (runs, samples, n)
    out = KernelOut(
        p=np.full(shape, np.nan),
        v=np.full(shape, np.nan),
        a=np.full(shape, np.nan),
        u=np.full(shape, np.nan),
        mode=np.zeros(shape, dtype=np.int8),
        metrics=np.zeros((runs, n, len(METRICS))),
        done=np.zeros(runs, dtype=np.int64),
        coll_t=np.full(runs, np.nan),
        coll_i=np.full(runs, -1, dtype=np.int64),
        du=np.zeros((runs, samples, n) if plan.safety and keep else (runs, 1, n)),
        gc=np.full((runs, n, gapcheck.N_EVENTS), np.nan),
        keep=keep,
    )
    check_law(structure.law, "controller.kind")
    check_law(structure.fb_law, "fallback.kind")
    fits = specialise and ls.fits(structure.law, plan)
    if lockstep and not fits:
        raise SimulationError(
            "lockstep: this batch is not the lockstep kernel's case"
            " (see platoonlab.sim.lockstep.fits)"
        )
    if fits and (lockstep or (lockstep is None and runs >= ls.MIN_RUNS)):
        sig = (typeof(plan), typeof(out))  # type: ignore[no-untyped-call]
        ensure_compiled(ls.run_lockstep, sig, "the lockstep batch kernel, about 1-3 min")
        ls.run_lockstep(plan, out)
    else:
        kernel = compiled(structure.law, plan, out, specialise=specialise)
        kernel(structure.law, structure.fb_law, plan, out)
    return BatchResult(
        structure=structure,
        metrics=out.metrics,
        samples=out.done,
        collision_time=out.coll_t,
        collision_vehicle=out.coll_i,
        t=np.arange(plan.n_steps + 1, dtype=np.float64) * plan.dt,
        p=out.p if keep else None,
        v=out.v if keep else None,
        a=out.a if keep else None,
        u=out.u if keep else None,
        mode=out.mode if keep else None,
        du=out.du if keep and plan.safety else None,
        detections=out.gc if plan.gap_check else None,
    )


def run_batch(
    configs: Sequence[Config],
    *,
    keep: bool = False,
    seeds: Sequence[int] | None = None,
    leaders: Sequence[LeaderInput | None] | None = None,
) -> BatchResult:
    """Simulate many runs of one platoon structure at once.

    ``configs``: one :class:`~platoonlab.config.Config` per run (build variants with
    ``Config.replace({"controller.kp": ...})``); they must share the structure listed in
    :mod:`platoonlab.sim.plan` and may differ in every numeric parameter. ``seeds``: the
    random seed of each run (default: each config's ``comms.seed``); give distinct seeds
    for Monte-Carlo repetitions, every run then draws from its own independent streams.
    ``leaders``: one entry per run, a leader object (:class:`~platoonlab.sim.leader.LeaderInput`,
    e.g. a :class:`~platoonlab.scenario.LeaderProfile`) that replaces that run's
    ``[[leader.segments]]``, or None to keep them; a bad one raises
    :class:`~platoonlab.errors.InputError`. ``keep``: also return the trajectories (memory
    ``5 R (T+1) N`` floats); metrics are always accumulated on the fly. A batch of one
    equals :func:`platoonlab.simulate` to the last bit. Runs are stepped in one thread, one
    after the other or, for the common case of :func:`platoonlab.sim.lockstep.fits`, blocks
    of runs in lockstep (the same results); split a large batch across processes to use
    more cores.
    """
    structure, plan, _ = build(configs, seeds, leaders)
    return run_plan(structure, plan, keep=keep)
