"""The native engine of maneuver runs: the shared step pipeline driven from Python.

A run with ``[[maneuvers]]`` changes lanes, links and desired gaps while it runs, which the
batch kernels (:mod:`platoonlab.sim.kernel`, :mod:`platoonlab.sim.lockstep`) do not model;
:func:`simulate_maneuvers` steps it here instead, per step ``k`` (``t_k = k dt``):

1. the lane-aware gaps of the platoon and the intruders (:mod:`platoonlab.maneuver.sensing`)
   from the lanes of the last controller tick;
2. at a controller tick, every slot's :class:`~platoonlab.maneuver.agent.VehicleAgent` on
   its observation (own p and v, its range sensor's reading with the law's own noise draw,
   the held broadcasts of its links) and the messages delivered to it (sent at least Δ
   before), and its ``w, e, l_on, u_ovr, no_apred`` into the step state;
3. steps 1-4 of the shared pipeline (:func:`platoonlab.step.pipeline.control_step`, the
   code SUMO and the runtime run);
4. record, lane-aware collisions (gap <= 0 between vehicles of one lane), then advance the
   plants with the kernel's exact ZOH step (:func:`platoonlab.model.limits.advance_c`, its
   coefficients), the intruders' with their follower's.

While no maneuver acts the run is the batch kernel's to the last bit (the same pipeline,
plant and gaps: ``tests/maneuver/test_stepped.py``; the pipeline itself is held to the
kernel by ``tests/sim/test_pipeline.py``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from platoonlab import sensors
from platoonlab.config import Config
from platoonlab.maneuver import traffic as tr
from platoonlab.maneuver.agent import VehicleAgent
from platoonlab.maneuver.plan import ManeuverPlan, build_plan
from platoonlab.maneuver.protocol import ManeuverMessage
from platoonlab.maneuver.sensing import NOBODY, lane_gaps
from platoonlab.model.limits import advance_c
from platoonlab.sim import metrics as mx
from platoonlab.sim.engine import check_law
from platoonlab.sim.kernel import (
    M_AMAX,
    M_EMAX,
    M_ESQ,
    M_FBN,
    M_FBT,
    M_GAP,
    M_JERK,
    M_SFMAX,
    M_SFN,
    M_SFT,
    METRICS,
)
from platoonlab.sim.leader import LeaderInput
from platoonlab.sim.plan import build
from platoonlab.sim.result import SimulationResult
from platoonlab.step import maneuvers as glue
from platoonlab.step import stages
from platoonlab.step.laws import LawAddress
from platoonlab.step.pipeline import NEXT_CTRL, compiled_step, fresh_state

F = npt.NDArray[np.float64]


def simulate_maneuvers(config: Config, leader: LeaderInput | None = None) -> SimulationResult:
    """Simulate ``config`` (with ``[[maneuvers]]``) and return its :class:`SimulationResult`
    with ``lanes``, ``maneuver_events`` and ``traffic`` (see the module docstring)."""
    mp = build_plan(config)
    structure, kp, _ = build([config], leaders=None if leader is None else [leader])
    check_law(structure.law, "controller.kind")
    check_law(structure.fb_law, "fallback.kind")
    st = fresh_state(kp, 0)
    step = compiled_step(kp, st)
    law, fb = LawAddress(structure.law), LawAddress(structure.fb_law)
    return _Run(config, mp, kp, st).run(step, law, fb)


class _Run:
    """One maneuver run's loop and records."""

    def __init__(self, config: Config, mp: ManeuverPlan, kp: Any, st: Any) -> None:
        self.config, self.mp, self.kp, self.st = config, mp, kp, st
        self.n = n = mp.n
        self.cars = mp.traffic
        k_cars = len(self.cars)
        self.agents = [VehicleAgent(mp, i) for i in range(n)]
        self.queue: list[ManeuverMessage] = []
        self.events: list[dict[str, Any]] = []
        self.length = np.concatenate([kp.length[0], [c.length for c in self.cars]])
        self.tp = np.full(k_cars, np.nan)  # intruders' p, v, a
        self.tv = np.full(k_cars, np.nan)
        self.ta = np.zeros(k_cars)
        self.tstop = np.zeros(k_cars, dtype=np.bool_)
        self._last_hit: dict[int, bool] = {}  # an intruder's gap was <= 0 at the last step

    def lanes(self, t: float) -> npt.NDArray[np.int64]:
        own = [ag.lane for ag in self.agents]
        return np.array(own + [tr.lane(c, t) for c in self.cars], dtype=np.int64)

    def run(self, step: Any, law: Any, fb: Any) -> SimulationResult:
        kp, st, n = self.kp, self.st, self.n
        dt, steps = kp.dt, kp.n_steps
        ring, coef = kp.ring, kp.coef[0]
        p, v, a = kp.p_init[0].copy(), kp.v_init[0].copy(), np.zeros(n)
        allow, vmax = kp.allow_rev[0], kp.vmax[0]
        stopped = np.array([v[i] <= 0.0 and not allow[i] for i in range(n)])
        k_cars = len(self.cars)
        rec = {name: np.full((steps + 1, n), np.nan) for name in ("p", "v", "a", "u", "du")}
        rec_gap = np.full((steps + 1, n), np.nan)
        rec_ahead = np.full((steps + 1, n), NOBODY, dtype=np.int64)
        lanes_rec = np.zeros((steps + 1, n), dtype=np.int8)
        mode = np.zeros((steps + 1, n), dtype=np.int8)
        tp_rec = np.full((steps + 1, k_cars), np.nan)
        tv_rec = np.full((steps + 1, k_cars), np.nan)
        tl_rec = np.full((steps + 1, k_cars), tr.ABSENT, dtype=np.int8)
        car_collisions: list[dict[str, Any]] = []
        seed = kp.seeds[0]
        gap_bias, gap_std = kp.sensors[0, sensors.GAP], kp.sensors[0, sensors.GAP + 1]
        done = steps + 1
        for k in range(steps + 1):
            t = k * dt
            slot = k % ring
            self.spawn(t, p, v)
            lanes = self.lanes(t)
            tracks = np.array(
                [ag.lane == 1 and ag.phase != "left" and i > 0 for i, ag in enumerate(self.agents)]
                + [False] * k_cars
            )
            allp = np.concatenate([p, self.tp])
            allv = np.concatenate([v, self.tv])
            g = lane_gaps(allp, allv, self.length, lanes, n, tracks)
            period = kp.ctrl_period[0]
            if period == 0.0 or t >= st.clock[NEXT_CTRL] - stages.EPS * dt:
                self.tick(t, k, p, g.sensed, seed, gap_bias, gap_std)
            step(law, fb, kp, 0, k, slot, p, v, a, stopped, g.sensed, g.rate, st)
            rec["p"][k], rec["v"][k], rec["a"][k], rec["u"][k] = p, v, a, st.u_ll
            rec["du"][k] = st.dnom
            rec_gap[k] = g.physical[:n]
            rec_ahead[k] = g.ahead[:n]
            lanes_rec[k] = lanes[:n]
            tp_rec[k], tv_rec[k], tl_rec[k] = self.tp, self.tv, lanes[n:]
            for i in range(n):
                mode[k, i] = stages.mode_code(i, bool(st.fallback[i]), bool(stopped[i]))
            hit = False
            for c in range(k_cars):
                gc = g.physical[n + c]
                if gc <= 0.0 and not self._last_hit.get(c, False):  # an onset
                    ahead = int(g.ahead[n + c])
                    car_collisions.append(
                        {"t": t, "vehicle": None, "intruder": c, "predecessor": ahead, "gap": gc}
                    )
                self._last_hit[c] = bool(gc <= 0.0)
                hit = hit or gc <= 0.0
            hit = hit or bool(np.any(g.physical[:n] <= 0.0))  # NaN (nothing ahead): False
            if hit and kp.stop_on_collision:
                done = k + 1
                break
            if k == steps:
                break
            for i in range(n):
                p[i], v[i], a[i], u_app, stopped[i] = advance_c(  # type: ignore[call-arg]
                    p[i], v[i], a[i], st.u_ll[i], *coef[i], vmax[i], allow[i], stopped[i]
                )
                st.hist[slot, i, 3] = u_app
            for c, car in enumerate(self.cars):
                if math.isnan(self.tp[c]):
                    continue
                f = car.follower
                self.tp[c], self.tv[c], self.ta[c], _, self.tstop[c] = advance_c(  # type: ignore[call-arg]
                    self.tp[c], self.tv[c], self.ta[c], tr.command(car, t), *coef[f],
                    math.inf, False, self.tstop[c],
                )  # fmt: skip
        return self.result(
            done, rec, rec_gap, rec_ahead, lanes_rec, mode, tp_rec, tv_rec, tl_rec, car_collisions
        )

    def spawn(self, t: float, p: F, v: F) -> None:
        """Intruders appear at their start beside their follower's gap."""
        for c, car in enumerate(self.cars):
            if math.isnan(self.tp[c]) and tr.lane(car, t) != tr.ABSENT:
                f = car.follower
                ahead = max(j for j in range(f) if self.agents[j].lane == 0)
                gap = p[ahead] - self.length[ahead] - p[f]
                self.tp[c], self.tv[c] = tr.spawn(car, float(p[f]), float(v[f]), float(gap))

    def tick(self, t: float, k: int, p: F, sensed: F, seed: Any, bias: float, std: float) -> None:
        """Every agent's controller tick, applied to the step state."""
        st, kp = self.st, self.kp
        due = [m for m in self.queue if m.t + self.mp.delay <= t + stages.EPS * kp.dt]
        if due:
            self.queue = [m for m in self.queue if m.t + self.mp.delay > t + stages.EPS * kp.dt]
        for i, ag in enumerate(self.agents):
            first, last = kp.rx_start[i], kp.rx_start[i + 1]
            gap = float(sensed[i])
            if bias != 0.0 or std != 0.0:  # the law's own draw (platoonlab.sensors.noisy)
                gap = float(sensors.noisy(gap, bias, std, sensors.GAP, seed, i, k))
            obs = glue.observation(
                st, kp.link_src, first, last, t, float(p[i]), float(st.mv[i]), gap
            )
            sent = ag.tick(obs, [m for m in due if m.to(i)])
            for msg in sent:
                self.queue.append(msg)
                self.events.append(msg.event(self.mp.maneuvers[msg.maneuver].kind))
            glue.apply(ag, st, i, kp.link_src, first, last)

    def result(
        self,
        done: int,
        rec: dict[str, F],
        gap: F,
        ahead: npt.NDArray[np.int64],
        lanes: npt.NDArray[np.int8],
        mode: npt.NDArray[np.int8],
        tp: F,
        tv: F,
        tl: npt.NDArray[np.int8],
        car_collisions: list[dict[str, Any]],
    ) -> SimulationResult:
        kp, config, n = self.kp, self.config, self.n
        dt = kp.dt
        t = np.arange(done, dtype=np.float64) * dt
        cut = {name: x[:done] for name, x in rec.items()}
        gap, ahead, lanes, mode = gap[:done], ahead[:done], lanes[:done], mode[:done]
        h = np.array([x.headway for x in config.vehicles])
        d = np.array([x.standstill for x in config.vehicles])
        err = gap - (h * cut["v"] + d)
        err[:, 0] = np.nan
        collisions = mx.collisions(t, gap)
        for ev in collisions:
            row = round(ev["t"] / dt)
            j = int(ahead[row, ev["vehicle"]])
            ev["predecessor"] = j if j < n else None
            if j >= n:
                ev["intruder"] = j - n
        collisions += car_collisions
        collisions.sort(key=lambda ev: ev["t"])
        du = cut["du"] if kp.safety else None
        metrics = self.metrics(cut, gap, err, mode, done)
        return SimulationResult(
            config=config,
            t=t,
            p=cut["p"],
            v=cut["v"],
            a=cut["a"],
            u=cut["u"],
            gap=gap,
            spacing_error=err,
            mode=mode,
            collisions=collisions,
            fallback=mx.fallback_episodes(t, mode),
            stopped_early=done < kp.n_steps + 1,
            vehicle_metrics=mx.vehicle_metrics(metrics, done, dt, safety=du is not None),
            safety_departure=du,
            interventions=[] if du is None else mx.interventions(t, du, dt),
            lanes=lanes,
            maneuver_events=list(self.events),
            traffic=tr.TrafficTrace(
                p=tp[:done],
                v=tv[:done],
                lane=tl[:done],
                length=tuple(c.length for c in self.cars),
                follower=tuple(c.follower for c in self.cars),
                maneuver=tuple(c.maneuver for c in self.cars),
            )
            if self.cars
            else None,
        )

    def metrics(
        self, rec: dict[str, F], gap: F, err: F, mode: npt.NDArray[np.int8], done: int
    ) -> F:
        """The kernel's per-vehicle accumulators (:data:`~platoonlab.sim.kernel.METRICS`),
        on the lane-aware gaps (samples without a gap ahead left out)."""
        n, dt = self.n, self.kp.dt
        out = np.zeros((n, len(METRICS)))
        out[:, M_GAP] = np.inf
        for i in range(1, n):
            e = err[:, i][np.isfinite(err[:, i])]
            g = gap[:, i][np.isfinite(gap[:, i])]
            if e.size:
                out[i, M_EMAX] = np.max(np.abs(e))
                out[i, M_ESQ] = float(np.sum(e * e))
            if g.size:
                out[i, M_GAP] = float(np.min(g))
        a = rec["a"]
        out[:, M_AMAX] = np.max(np.abs(a), axis=0)
        if done > 1:
            out[:, M_JERK] = np.max(np.abs(np.diff(a, axis=0)), axis=0) / dt
        out[:, M_FBT] = np.sum(mode == stages.FALLBACK, axis=0) * dt
        out[:, M_FBN] = self.st.episodes
        if self.kp.safety:
            du = rec["du"]
            on = du != 0.0
            start = on & ~np.vstack([np.zeros((1, n), dtype=np.bool_), on[:-1]])
            out[:, M_SFN] = start.sum(axis=0)
            out[:, M_SFT] = on.sum(axis=0) * dt
            out[:, M_SFMAX] = np.nan_to_num(np.nanmax(np.abs(np.where(on, du, 0.0)), axis=0))
        return out
