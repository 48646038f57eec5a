"""Soundness of the robust-delay test against the simulator (slow: runs the engine).

Issue 16: "every case certified by the robust-delay test stays stable in long simulations
with random delays drawn inside [Δ_min, Δ_max], including adversarial switching patterns".
The source of every verdict below is :func:`platoonlab.sim.simulate` on the config the
analysis certified, linear (no limits, no noise, no loss, reverse allowed, collisions do
not end the run), cruising at 10 m/s after a short leader step. Beacons every step or at
7, 10 or 30 Hz (periods off the 0.01 s grid: irregular gaps), the law every step or at 10
or 30 Hz over a 50 Hz low level (30 Hz: ticks not aligned, the longer hold).

The growth criterion. Let ``R_2`` and ``R_3`` be the RMS of all followers' spacing errors
over the middle and the last third of a run of length T. A loop that grows carries a mode
``e^{λt}``, λ > 0, which the jitter excites again and again, so ``R_3 / R_2 -> e^{λT/3}``.
A stable loop forgets the leader's step within the first third and is then driven by a
stationary forcing (the uniform draws i.i.d. per packet, the square waves periodic, the
telegraph i.i.d. per block), so ``R_3 / R_2 -> 1``. The mean square of a stationary signal
of correlation time ``t_c`` over a window W fluctuates by about ``sqrt(2 t_c / W)``
(relative), its RMS by half that, and the ratio of two windows' RMS by about
``sqrt(t_c / W)``. The slowest, lightly damped loops drawn here ring for ``t_c`` of about
20 s: at T = 1200 s (W = 400 s) that is 0.22, and ``R_3 <= GROWTH_MAX R_2`` with
GROWTH_MAX = 2 lies 4.5 of those above 1, while it flags any growth with
``λ > 3 ln 2 / T`` (0.0017/s). Measured: at T = 300 s (deviation 0.45) about 650 runs of
certified cases while writing this file gave 0.98-1.45, the largest from random telegraphs
on a lightly damped PF loop, whose links close no loop (so it cannot be unstable); at
T = 1200 s, 350 runs of 70 drawn cases (scaled gains up to 0.875, half of them BD or
BDL) gave 0.96-1.09; the uncertified case below 8e4.
The square waves' half-periods are kept <= 5 s, so that a window holds >= 40 periods.

The adversarial patterns (tests/analysis/switching_jitter.py) switch each packet's delay
between the two extremes of the interval the analysis takes for that model, ``Δ ± extra``:
a square wave with half-period π/(2ω) (a parametric resonance: a periodic coefficient
pumps a mode of frequency ω hardest at twice that frequency) and π/ω, ω being where the
loop seen by the link delays peaks (:func:`platoonlab.analysis.robust_delay_loop.link_resonance`),
the fastest switching (every packet), and a random telegraph with that dwell.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as hs

from platoonlab.analysis import interconnection as ic_
from platoonlab.analysis.platoon_stability import stability
from platoonlab.analysis.robust_delay import RobustDelay, robust_delay
from platoonlab.analysis.robust_delay_loop import link_resonance, peaks, structure
from platoonlab.config import Config, parse
from platoonlab.sim import SimulationResult, simulate

pytestmark = pytest.mark.slow

TOY = f"{Path(__file__).resolve().parent / 'switching_jitter.py'}:switching"
DURATION = 1200.0  # [s]
DT = 0.01  # [s]
CRUISE = 10.0  # [m/s]
GROWTH_MAX = 2.0  # R_3 / R_2 above which a run grows (module docstring)
HALF_MAX = 5.0  # longest half-period of a square wave [s] (module docstring)


def case(
    *,
    n: int = 4,
    topology: str = "bd",
    gains: tuple[float, float, float] = (0.1, 0.61, 0.41),
    headway: float = 0.78,
    taus: tuple[float, ...] = (0.9,),
    delay: float = 0.05,
    own: bool = True,
    beacons: float | None = None,
    control: tuple[float, float] | None = None,
    jitter: dict[str, Any] | None = None,
) -> Config:
    """A linear cruising platoon; ``beacons``: the beacon rate [Hz] (None: every step),
    ``control``: the controller's and the low level's rates [Hz] (None: every step)."""
    kp, kv, ka = gains
    comms: dict[str, Any] = {"delay": delay}
    if jitter is not None:
        comms["jitter"] = jitter
    controller: dict[str, Any] = {
        "kind": "linear",
        "kp": kp,
        "kv": kv,
        "ka": ka,
        "delay_own_state": own,
    }
    doc: dict[str, Any] = {
        "platoon": {"vehicles": n, "topology": topology},
        "vehicle": {"tau": taus[0], "allow_reverse": True},
        "vehicles": [{"index": i, "tau": taus[i % len(taus)]} for i in range(1, n)],
        "spacing": {"headway": headway, "standstill": 0.6},
        "controller": controller,
        "comms": comms,
        "sim": {
            "duration": DURATION,
            "dt": DT,
            "stop_on_collision": False,
            "initial": {"speeds": [CRUISE] * n},
        },
        "leader": {"segments": [{"kind": "step", "start": 1.0, "end": 3.0, "value": 0.5}]},
    }
    if beacons is not None:
        comms["rate"] = beacons
    if control is not None:
        controller["rate"], low = control
        doc["lowlevel"] = {"rate": low}
    return parse(doc)


def verdict(config: Config) -> RobustDelay:
    """The continuous-time robust-delay verdict with the exact constant-delay answer it
    builds on (the lifted test's cases: tests/analysis/test_robust_delay_lifted.py)."""
    exact = stability(ic_.build(config))
    return robust_delay(config, exact.stable, exact.delay_margin, lifted=False)


def send_period(config: Config) -> float:
    """The time between two packets of a link [s] (one step without a beacon rate)."""
    rate = config.comms.rate
    return DT if rate is None else 1.0 / rate


def growth(res: SimulationResult) -> float:
    """``R_3 / R_2`` of the module docstring; inf when the run diverged to inf/NaN."""
    e = res.spacing_error[:, 1:]
    if not np.all(np.isfinite(e)):
        return math.inf
    third = len(res.t) // 3
    mid = float(np.sqrt(np.mean(e[third : 2 * third] ** 2)))
    last = float(np.sqrt(np.mean(e[2 * third :] ** 2)))
    return last / mid


def patterns(config: Config, extra: float) -> dict[str, dict[str, Any]]:
    """The jitters every certified case is simulated with (module docstring)."""
    st = structure(config)
    omega = link_resonance(st, peaks(st))
    t_s = send_period(config)
    half = math.pi / omega if omega is not None and math.isfinite(omega) else t_s
    dwell = [max(1.0, round(min(h, HALF_MAX) / t_s)) for h in (half / 2, half)]
    return {
        "uniform": {"dist": "uniform", "max": extra},
        "resonant x2": {"dist": TOY, "extra": extra, "dwell": dwell[0]},
        "resonant": {"dist": TOY, "extra": extra, "dwell": dwell[1]},
        "every packet": {"dist": TOY, "extra": extra, "dwell": 1.0},
        "telegraph": {"dist": TOY, "extra": extra, "dwell": -dwell[0]},
    }


@settings(
    max_examples=8,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
)
@given(
    n=hs.integers(3, 5),
    topology=hs.sampled_from(["bd", "bdl", "tpf", "pf"]),
    kp=hs.floats(0.05, 1.2),
    kv=hs.floats(0.3, 2.5),
    ka=hs.floats(0.0, 0.6),
    headway=hs.floats(0.4, 1.2),
    taus=hs.lists(hs.floats(0.2, 1.0), min_size=1, max_size=3).map(tuple),
    delay=hs.floats(0.0, 0.2),
    own=hs.booleans(),
    beacons=hs.sampled_from([None, 10.0, 30.0, 7.0]),
    control=hs.sampled_from([None, (10.0, 50.0), (30.0, 50.0)]),
    extra=hs.floats(0.02, 0.4),
)
def test_every_certified_case_stays_bounded_under_random_and_switching_delays(
    n: int,
    topology: str,
    kp: float,
    kv: float,
    ka: float,
    headway: float,
    taus: tuple[float, ...],
    delay: float,
    own: bool,
    beacons: float | None,
    control: tuple[float, float] | None,
    extra: float,
) -> None:
    kw: dict[str, Any] = {
        "n": n,
        "topology": topology,
        "gains": (kp, kv, ka),
        "headway": headway,
        "taus": taus,
        "delay": delay,
        "own": own,
        "beacons": beacons,
        "control": control,
    }
    # the switching toy spans Δ ± extra (the analysis' interval for it); halve the extra
    # until that is certified
    for _ in range(4):
        worst = case(**kw, jitter={"dist": TOY, "extra": extra, "dwell": 1.0})
        rd = verdict(worst)
        assume(rd.nominal_stable)
        if rd.certified:
            break
        extra /= 2
    assume(rd.certified)
    for name, jit in patterns(worst, extra).items():
        config = case(**kw, jitter=jit)
        # uniform U(0, extra) lies inside Δ ± extra: certified as well
        assert verdict(config).certified, name
        ratio = growth(simulate(config))
        assert ratio <= GROWTH_MAX, f"{name}: R3/R2 = {ratio:.3g} ({kw}, extra {extra:.3g})"


def test_an_uncertified_switching_delay_beyond_the_margin_grows() -> None:
    """The criterion can fail: BD with kp = 1, kv = 2, ka = 0 on undelayed own states has the
    exact constant-delay margin 0.199 s (the report's) and the test does not certify links
    in [0, 1.05] s (ρ = 8.8); the delay switching between 0 and 1.05 s every 0.6 s (a
    parametric resonance found by scanning half-periods 0.4-0.8 s) grows: R_3 / R_2 = 8e4
    (7.9 at T = 300 s)."""
    kw: dict[str, Any] = {"topology": "bd", "gains": (1.0, 2.0, 0.0), "own": False}
    config = case(**kw, jitter={"dist": TOY, "extra": 1.0, "dwell": 60.0})
    rd = verdict(config)
    assert rd.nominal_stable
    assert rd.delay_margin == pytest.approx(0.199, abs=1e-3)
    assert not rd.certified
    assert rd.delay_max > rd.delay_margin
    assert growth(simulate(config)) > 1e3 * GROWTH_MAX
