"""Synthetic recorded platoons of known tau, delay, loss, noise and clock offsets.

The truth is the config's own controller law (control/linear.py, eq.
``control_input_with_uniform_delay``) closing the loop around the exact ZOH lag of
model/lag.py, with every state the law uses delayed by ``delay``; the leader follows a
rich acceleration profile (steps, a ramp and two sines). The "recording" samples it like
a real platform: per-vehicle clocks, sensor noise, dropped messages, and V2V beacons with
a delay distribution and Bernoulli loss.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from platoonlab.config import Config
from platoonlab.experiment.tracks import LinkTrack, Recording, Series, VehicleTrack
from platoonlab.model.lag import zoh_coefficients

TAUS = [0.9, 0.7, 1.1, 0.9]  # [s] heterogeneous lags the identification must find
OFFSETS = [0.0, 0.3, -0.2, 0.5]  # [s] each vehicle's clock minus the leader's
NOISE = {"p": 0.005, "v": 0.01, "a": 0.05, "gap": 0.02}  # sensor std [m, m/s, m/s^2, m]
DELAY, JITTER, LOSS = 0.05, 0.02, 0.1  # V2V: delay + U(0, jitter) [s], Bernoulli loss
DURATION = 40.0  # [s] step, dip and two sines of the leader (leader_accel below)


@dataclass(frozen=True)
class Truth:
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    u: np.ndarray
    gap: np.ndarray
    taus: np.ndarray


def leader_accel(t: np.ndarray) -> np.ndarray:
    """[m/s^2]: +0.1 from 5 s, a dip at 15 s, sines, a brake at 50 s (an exciting profile)."""
    u = np.where(t >= 5.0, 0.1, 0.0)
    u = u + np.where((t >= 15.0) & (t < 15.0 + np.pi), -0.25 * np.sin(t - 15.0), 0.0)
    u = u + np.where((t >= 22.0) & (t < 40.0), 0.15 * np.sin(1.3 * (t - 22.0)), 0.0)
    u = u + np.where((t >= 40.0) & (t < 48.0), 0.1 * np.sin(3.0 * (t - 40.0)), 0.0)
    return np.where(t >= 50.0, -0.2, u)


def platoon(
    config: Config,
    duration: float = 60.0,
    dt: float = 0.02,
    taus: list[float] | None = None,
    delay: float | None = None,
    leader: Callable[[np.ndarray], np.ndarray] = leader_accel,
) -> Truth:
    n = config.n
    tau = np.array(taus if taus is not None else [v.tau for v in config.vehicles], float)
    delay = config.delay if delay is None else delay
    lag = round(delay / dt)
    steps = round(duration / dt) + 1
    t = np.arange(steps) * dt
    c = zoh_coefficients(tau, dt)
    hw = np.array([v.headway for v in config.vehicles])
    sd = np.array([v.standstill for v in config.vehicles])
    ln = np.array([v.length for v in config.vehicles])
    params = [config.controller_cls.pack(v.gains, v, config) for v in config.vehicles]
    nbrs = [np.array(config.topology.neighbors[i], dtype=np.int64) for i in range(n)]
    law = config.controller_cls.law
    p = np.zeros((steps, n))
    v = np.zeros((steps, n))
    a = np.zeros((steps, n))
    u = np.zeros((steps, n))
    for i in range(1, n):
        p[0, i] = p[0, i - 1] - sd[i] - ln[i - 1]
    u0 = leader(t)
    known = np.ones(n, dtype=np.bool_)
    mem = np.zeros(0)
    nan = float("nan")
    for k in range(steps):
        d = max(k - lag, 0)
        u[k, 0] = u0[k]
        for i in range(1, n):
            u[k, i] = law(
                i, nbrs[i], p[d], v[d], a[d], u[d], known, nan, nan, hw, sd, ln, params[i], mem, dt
            )
        if k + 1 < steps:
            a[k + 1] = c.a_a * a[k] + c.a_u * u[k]
            v[k + 1] = v[k] + c.v_a * a[k] + c.v_u * u[k]
            p[k + 1] = p[k] + c.p_v * v[k] + c.p_a * a[k] + c.p_u * u[k]
    gap = np.full((steps, n), np.nan)
    gap[:, 1:] = p[:, :-1] - p[:, 1:] - ln[:-1]
    return Truth(t, p, v, a, u, gap, tau)


def record(
    truth: Truth,
    links: tuple[tuple[int, int], ...] = (),
    *,
    epoch: float = 1000.0,
    offsets: list[float] | None = None,
    noise: dict[str, float] | None = None,
    drop: float = 0.0,
    beacon_rate: float = 10.0,
    delay: float = 0.05,
    jitter: float = 0.02,
    loss: float = 0.0,
    seed: int = 0,
    command_kind: str = "acceleration",
) -> tuple[Recording, dict[tuple[int, int], int]]:
    """The recording of ``truth`` and the true number of lost beacons per link.

    Stamps of vehicle i are ``epoch + t + offsets[i]``; ``noise`` std per signal name;
    ``drop`` the fraction of sensor messages missing; V2V delay ``delay + U(0, jitter)``.
    """
    rng = np.random.default_rng(seed)
    n = truth.p.shape[1]
    off = np.zeros(n) if offsets is None else np.asarray(offsets, float)
    noise = noise or {}
    tracks = []
    for i in range(n):
        stamps = epoch + truth.t + off[i]
        sigs = {}
        cols = {"p": truth.p, "v": truth.v, "a": truth.a, "u": truth.u, "gap": truth.gap}
        if command_kind == "speed":
            # A velocity-commanded robot: tau v' + v = v_cmd (its derivative is eq.
            # vehicel_model), so v_cmd = v + tau a, which ramps with slope u over a step; a
            # robot holds each set-point, so record the value that, held over the step,
            # drives the lag the same (its mid-step value, exact to O(dt^2)).
            dt = float(truth.t[1] - truth.t[0])
            cols["u"] = truth.v + truth.taus * truth.a + 0.5 * dt * truth.u
        for name, arr in cols.items():
            if name == "gap" and i == 0:
                continue
            y = arr[:, i] + rng.normal(0.0, noise.get(name, 0.0), arr.shape[0])
            keep = rng.random(arr.shape[0]) >= (drop if name != "u" else 0.0)
            sigs[name] = Series.build(stamps[keep], y[keep])
        tracks.append(VehicleTrack(i, sigs))
    tracks_links = {}
    lost: dict[tuple[int, int], int] = {}
    period = 1.0 / beacon_rate
    send_t = np.arange(0.0, truth.t[-1], period)
    for j, i in links:
        seq = np.arange(1, send_t.size + 1)
        ok = rng.random(send_t.size) >= loss
        # Lost beacons after the last received one cannot be seen: count the visible ones.
        last = np.flatnonzero(ok)
        first, final = last[0], last[-1]
        lost[(j, i)] = int(np.sum(~ok[first : final + 1]))
        d = delay + rng.uniform(0.0, jitter, send_t.size)
        sent = epoch + send_t + off[j]
        received = epoch + send_t + d + off[i]
        tracks_links[(j, i)] = LinkTrack.build(j, i, seq[ok], sent[ok], received[ok])
    rec = Recording(tuple(tracks), tracks_links, command_kind, "synthetic")  # type: ignore[arg-type]
    return rec, lost
