"""Mean-square string gains under Bernoulli loss (platoonlab.analysis.mean_square_gain).

Sources: the loss-free sampled steady response (platoonlab.analysis.sampled_response, held to
the simulator within 1 % by tests/analysis/test_sampled_sim.py); batch Monte-Carlo of the
simulator (platoonlab.sim.engine.run_batch) on the paper's platform made linear
(tests/analysis/sampled_cases.py), every run with its own loss stream.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis import mean_square_gain as msg
from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.mean_square import jump_system, second_moment_radius
from platoonlab.analysis.sampled_model import lift, spec_of
from platoonlab.config import Config
from platoonlab.sim.engine import run_batch

AT_REST = {"sim.initial": {"speeds": [0.0] * 4}}


def test_jump_system_sums_to_the_lifted_loop() -> None:
    spec = spec_of(platform())
    fj = msg.forced_jump(spec)
    whole = fj.a0.copy()
    for k, step in enumerate(fj.d):
        for _, d in step:
            whole[k] += d
    np.testing.assert_array_equal(whole, lift(spec, fine_links=True).a)


def test_loss_free_mean_response_has_the_sampled_fundamental() -> None:
    # The period mean of C ξ_φ is the forcing-frequency component of sampled_response.
    spec = spec_of(platform())
    fj = msg.forced_jump(spec)
    w = np.array([0.05, 0.7, 4.0, 20.0])
    xi = msg.mean_response(fj, msg.mean_matrices(fj, np.zeros(len(spec.links))), w)
    fundamental = (xi @ fj.c.T).mean(axis=1)
    harm = sr.Harmonic.of(lift(spec, fine_links=True))
    np.testing.assert_allclose(fundamental, harm.outputs(w), rtol=1e-9, atol=1e-12)


def test_loss_free_gains_are_the_rms_ratios_of_the_steady_response() -> None:
    spec = spec_of(platform())
    fj = msg.forced_jump(spec)
    adj = msg.adjoint(fj, np.zeros(len(spec.links)))
    w = np.array([0.3, 3.0])
    xi = msg.mean_response(fj, adj.abar, w)
    rms = np.sqrt(0.5 * np.mean(np.abs(xi @ fj.c.T) ** 2, axis=1))
    pos, err = msg.gains(adj, w)
    np.testing.assert_allclose(pos, rms[:, 1:4] / rms[:, :3], rtol=1e-12)
    np.testing.assert_allclose(err, rms[:, 5:] / rms[:, 4:6], rtol=1e-12)


def jump_monte_carlo(
    fj: msg.ForcedJump, q: float, omega: float, runs: int, seed: int
) -> np.ndarray:
    """Time-averaged y² of the jump system itself, stepped with drawn arrivals (per run),
    from the mean's steady state (the leader's block then has no transient to integrate)."""
    rng = np.random.default_rng(seed)
    steps, nx = fj.b.shape
    periods, settle = 2000, 300
    xi = msg.mean_response(fj, msg.mean_matrices(fj, np.full(len(fj.spec.links), q)), [omega])
    x = np.repeat(xi[0, 0].real[None], runs, axis=0)
    acc = np.zeros((runs, fj.c.shape[0]))
    for n in range(settle + periods):
        for k in range(steps):
            if n >= settle:
                acc += (x @ fj.c.T) ** 2
            kk = n * steps + k
            a = np.broadcast_to(fj.a0[k], (runs, nx, nx)).copy()
            for _, d in fj.d[k]:
                got = rng.random(runs) >= q
                a[got] += d
            x = np.einsum("rij,rj->ri", a, x) + np.cos(omega * kk * fj.timing.base) * fj.b[k]
    return acc / (periods * steps)


@pytest.mark.slow
def test_gains_match_a_monte_carlo_of_the_jump_system() -> None:
    # The jump system is the analysis' own model; this checks the moment algebra (means,
    # adjoint fixed point, the 2θ terms averaging out) against drawing the modes.
    spec = spec_of(platform(AT_REST, topology="pf"))
    fj = msg.forced_jump(spec)
    q, omega = 0.4, 2 * math.pi / (fj.timing.base * 100)
    adj = msg.adjoint(fj, np.full(len(spec.links), q))
    predicted = msg.powers(adj, [omega])[0]
    measured = jump_monte_carlo(fj, q, omega, runs=24, seed=3)
    m = measured.mean(axis=0)
    se = measured.std(axis=0, ddof=1) / np.sqrt(measured.shape[0])
    assert np.all(np.abs(m[1:] - predicted[1:]) <= 5 * se[1:] + 1e-3 * predicted[1:]), (
        m, predicted, se)  # fmt: skip


# The simulator check: the paper's platform (MPF r = 2, 10 Hz beacons) at rest, 30 % loss,
# the leader driven at ω = π rad/s, where loss moves every gain (loss-free P1/P0 = 0.157,
# E2/E1 = 0.490, E3/E2 = 0.247; at q = 0.3: 1.292, 0.653, 0.506).
MC_LOSS = 0.3
MC_OMEGA = math.pi  # [rad/s]: 2 s per period, a whole number of 0.02 s base steps
MC_AMPLITUDE = 0.05  # [m/s²]
MC_SETTLE = 60.0  # [s]: ρ₂ <= 0.965 per 0.1 s, so the start decays below 1e-9 by then
MC_WINDOW = 100.0  # [s]: 50 forcing periods, 1000 hyperperiods
MC_RUNS = 48


def steady_start(fj: msg.ForcedJump, q: float) -> tuple[float, float]:
    """``(phase, speed)`` of the leader's sine segment and every vehicle's initial speed
    that put the leader at t = 0 on its steady mean response with a(0) = 0, so its double
    integrator has no transient to carry (a speed offset would turn held positions into a
    spacing error the analysis' zero-mean input does not have)."""
    xi = msg.mean_response(fj, msg.mean_matrices(fj, np.full(len(fj.spec.links), q)), [MC_OMEGA])
    lay = fj.layout
    xa, xv = xi[0, 0, lay.plant(0, 2)], xi[0, 0, lay.plant(0, 1)]
    psi = math.pi / 2 - float(np.angle(xa))  # Re(e^{jψ} ξ_a) = 0
    speed = float((MC_AMPLITUDE * np.exp(1j * psi) * xv).real)
    return psi + math.pi / 2, speed  # A sin(ωt + φ) = Re(A e^{j(φ - π/2)} e^{jωt})


def measured_powers(cfg: Config, b: int, runs: int) -> np.ndarray:
    """Per run, the time average of y² over the window, y the outputs of the analysis
    (positions, spacing errors) sampled on the base grid, less the ensemble's constant and
    linear trend (the leader's residual offset, common to every run)."""
    out = []
    for start in range(0, runs, 16):
        seeds = list(range(1 + start, 1 + min(start + 16, runs)))
        res = run_batch([cfg] * len(seeds), keep=True, seeds=seeds)
        assert res.p is not None
        assert res.v is not None
        h = np.array([veh.headway for veh in cfg.vehicles])
        e = res.p[:, :, :-1] - res.p[:, :, 1:] - h[None, None, 1:] * res.v[:, :, 1:]
        t = res.t[::b]
        late = t >= MC_SETTLE - 1e-9
        out.append(
            np.concatenate([res.p, e], axis=2)[:, ::b][:, late][
                :, : round(MC_WINDOW / (b * cfg.sim.dt))
            ]
        )
    y = np.concatenate(out)
    k = np.arange(y.shape[1], dtype=np.float64)
    basis = np.column_stack([np.ones_like(k), k])
    coef, *_ = np.linalg.lstsq(basis, y.mean(axis=0), rcond=None)
    y = y - (basis @ coef)[None]
    return (y**2).mean(axis=1)  # (runs, outputs)


def ratio_and_error(pw: np.ndarray, i: int, j: int) -> tuple[float, float]:
    """sqrt(mean P_i / mean P_j) over runs and its standard error (delta method on the
    run means, which are independent: every run has its own loss streams)."""
    r = pw.shape[0]
    mi, mj = pw[:, i].mean(), pw[:, j].mean()
    cov = np.cov(pw[:, i], pw[:, j]) / r
    g2 = mi / mj
    var_g2 = g2**2 * (cov[0, 0] / mi**2 + cov[1, 1] / mj**2 - 2 * cov[0, 1] / (mi * mj))
    return math.sqrt(g2), math.sqrt(max(var_g2, 0.0)) / (2 * math.sqrt(g2))


@pytest.mark.slow
def test_gains_match_batch_monte_carlo_of_the_simulator() -> None:
    base = platform(AT_REST)
    fj = msg.forced_jump(spec_of(base))
    phase, speed = steady_start(fj, MC_LOSS)
    cfg = platform(
        {"sim.initial": {"speeds": [speed] * 4}, "comms.loss": MC_LOSS,
         "sim.duration": MC_SETTLE + MC_WINDOW + 1.0, "sim.stop_on_collision": False},
        segments=[{"kind": "sine", "start": 0.0, "amplitude": MC_AMPLITUDE, "omega": MC_OMEGA,
                   "phase": phase}],
    )  # fmt: skip
    spec = spec_of(cfg)
    assert second_moment_radius(jump_system(spec), [MC_LOSS] * len(spec.links)) < 0.97
    adj = msg.adjoint(msg.forced_jump(spec), [MC_LOSS] * len(spec.links))
    pos, err = msg.gains(adj, [MC_OMEGA])
    free = msg.gains(msg.adjoint(fj, np.zeros(len(spec.links))), [MC_OMEGA])
    pw = measured_powers(cfg, fj.timing.b, MC_RUNS)
    n = cfg.n
    pairs = [(i, i - 1, pos[0, i - 1], free[0][0, i - 1]) for i in range(1, n)]
    pairs += [(n + i - 1, n + i - 2, err[0, i - 2], free[1][0, i - 2]) for i in range(2, n)]
    for i, j, predicted, loss_free in pairs:
        g, se = ratio_and_error(pw, i, j)
        # 4 standard errors of the run means; the window holds whole periods of the input
        # and of the hyperperiod, so its deterministic part averages exactly (no bias term).
        assert abs(g - predicted) <= 4 * se, (i, g, predicted, se)
        assert 4 * se < 0.5 * abs(predicted - loss_free), (i, se)  # the check can tell them apart
