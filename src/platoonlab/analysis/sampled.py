"""``sampled(config) -> SampledAnalysis``: the exact answer for the loop the simulator runs.

The continuous analysis (:mod:`platoonlab.analysis.interconnection`) is exact for the
paper's model, ``e^{-jωΔ}`` and all; the platform runs a sampled loop: a controller at
``controller.rate``, a low-level loop at ``lowlevel.rate``, beacons at ``comms.rate`` held
by the receiver. :mod:`~platoonlab.analysis.sampled_model` writes that loop, from the
kernel's own stages, as a periodic discrete-time system on its base grid;
:mod:`~platoonlab.analysis.sampled_response` gives its monodromy and steady responses.
Here the verdicts, named as the continuous ones:

``internally_stable``
    the spectral radius ρ of the followers' monodromy over one hyperperiod T_H is < 1.
``delay_margin``
    the largest Δ* such that ρ < 1 for every uniform Δ in [0, Δ*) (every link and the own
    states delayed by Δ): a scan, then bisection to :data:`DELAY_TOL`; null when the scan up
    to ``delay_searched_to`` found none.
``gain_margin``
    every follower's law multiplied by g: the interval (lower, upper) of g around 1 with
    ρ < 1 (the classical loop gain margins of the sampled loop, all laws together).
``position_ratio``, ``spacing_ratio``
    per vehicle, ``sup |P_i/P_{i-1}|`` and ``sup |E_i/E_{i-1}|`` of the forcing-frequency
    components over (0, π/T_H], with the peak frequency (0: the ω -> 0 limit).
``string_stable``
    internally stable and every ``||E_i/E_{i-1}|| <= 1`` (criterion ``error`` of
    :mod:`platoonlab.analysis.criteria`); ``string_criteria`` also gives ``position``.

Left out, as in every linear analysis: jerk and acceleration limits, the speed governor,
the no-reverse rule, sensor noise, the jitter (the delay is the nominal Δ; see the
robust-delay block) and losses (see the mean-square block); a timeout is assumed never to
trigger in nominal operation (checked against the held data's largest age).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from platoonlab.analysis import sampled_response as sr
from platoonlab.analysis.ratios import RatioNorm
from platoonlab.analysis.sampled_model import (
    SampledSpec,
    beacon_age,
    beacon_steps,
    lift,
    spec_of,
)
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

if TYPE_CHECKING:
    from platoonlab.analysis.report import AnalysisReport

STABLE_TOL = 1e-9  # ρ <= 1 - STABLE_TOL counts as stable [-]
STRING_TOL = 1e-9  # relative slack of a norm against 1, as the continuous report [-]
DELAY_TOL = 1e-4  # bisection tolerance of the delay margin [s]
GAIN_TOL = 1e-3  # relative bisection tolerance of the gain margins [-]
DELAY_SCAN = 20  # grid points of the delay scan [-]
DELAY_SEARCH = 2.0  # scan the delay up to this many times the continuous margin [-]
DELAY_SEARCH_MIN = 1.0  # ... and at least this far [s]
HISTORY_SCAN = 400  # most base steps of history a scanned delay may need [-]
GAIN_SEARCH = (1e-3, 1e3)  # range of the gain-margin search [-]


def applies(config: Config) -> bool:
    """True when the config runs a sampled loop: a controller rate or beacons."""
    beacons = config.comms.rate is not None or any(ln.rate is not None for ln in config.comms.links)
    return config.controller.rate is not None or beacons


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


@dataclass(frozen=True)
class SampledVehicle:
    """Follower ``index``: its sampled ratios beside the continuous ones."""

    index: int
    position_ratio: RatioNorm
    spacing_ratio: RatioNorm | None  # i >= 2

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "position_ratio": self.position_ratio.to_dict(),
            "spacing_ratio": None if self.spacing_ratio is None else self.spacing_ratio.to_dict(),
        }


@dataclass(frozen=True)
class SampledAnalysis:
    """The sampled loop's verdicts (see the module docstring)."""

    base_step: float  # T_b [s]
    hyperperiod: float  # T_H [s]
    nyquist: float  # π / T_H [rad/s]
    states: int  # size of the lifted state
    spectral_radius: float  # per hyperperiod
    delay: float  # the configured Δ [s]
    delay_margin: float  # [s]; inf: none found up to delay_searched_to
    delay_searched_to: float  # [s]
    gain_margin_lower: float  # [-]; 0: stable down to the search's end
    gain_margin_upper: float  # [-]; inf: stable up to the search's end
    vehicles: tuple[SampledVehicle, ...]
    notes: tuple[str, ...]

    @property
    def internally_stable(self) -> bool:
        return self.spectral_radius <= 1.0 - STABLE_TOL

    @property
    def string_stable(self) -> bool:
        """Criterion ``error``: internally stable and every ||E_i/E_{i-1}|| <= 1."""
        return self.internally_stable and all(
            v.spacing_ratio.holds for v in self.vehicles if v.spacing_ratio is not None
        )

    def criterion(self, name: str) -> dict[str, Any]:
        """``error`` or ``position`` as :mod:`platoonlab.analysis.criteria` defines them."""
        if name == "error":
            items = [v.spacing_ratio for v in self.vehicles if v.spacing_ratio is not None]
        else:
            items = [v.position_ratio for v in self.vehicles]
        if not items:
            return {"holds": self.internally_stable, "margin": None, "worst": "no follower i >= 2"}
        worst = max(items, key=lambda r: r.norm)
        margin = 1.0 - worst.norm
        where = "ω -> 0" if worst.omega == 0 else f"{worst.omega:.3g} rad/s"
        return {
            "holds": self.internally_stable and margin >= -STRING_TOL,
            "margin": margin if self.internally_stable else None,
            "worst": f"{worst.name} = {worst.norm:.4f} at {where}",
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "internally_stable": self.internally_stable,
            "spectral_radius": self.spectral_radius,
            "base_step": self.base_step,
            "hyperperiod": self.hyperperiod,
            "nyquist": self.nyquist,
            "states": self.states,
            "delay": self.delay,
            "delay_margin": _finite(self.delay_margin),
            "delay_searched_to": self.delay_searched_to,
            "gain_margin": {
                "lower": self.gain_margin_lower,
                "upper": _finite(self.gain_margin_upper),
            },
            "string_stable": self.string_stable,
            "string_criteria": {c: self.criterion(c) for c in ("error", "position")},
            "vehicles": [v.to_dict() for v in self.vehicles],
            "notes": list(self.notes),
        }


# ------------------------------------------------------------------------- stability
def radius(spec: SampledSpec) -> float:
    """ρ of the followers' monodromy of ``spec`` (on the followers' grid)."""
    return sr.spectral_radius(lift(spec, followers=True))


def _boundary(f: Callable[[float], bool], good: float, bad: float, tol: float) -> float:
    """Bisect between ``good`` (f true) and ``bad`` (f false) to ``tol``."""
    while abs(bad - good) > tol:
        mid = 0.5 * (good + bad)
        if f(mid):
            good = mid
        else:
            bad = mid
    return good


def delay_margin(spec: SampledSpec, search_to: float) -> tuple[float, float]:
    """``(Δ*, searched_to)``: the first uniform Δ with ρ >= 1 (inf when none up to
    ``searched_to``, which is ``search_to`` shortened to :data:`HISTORY_SCAN` steps)."""
    period = max(spec.ctrl_period, *(lk.period for lk in spec.links), spec.dt)
    top = min(search_to, HISTORY_SCAN * period)

    def ok(d: float) -> bool:
        return radius(spec.with_delay(d)) <= 1.0 - STABLE_TOL

    if not ok(0.0):
        return 0.0, top
    grid = np.linspace(0.0, top, DELAY_SCAN + 1)
    prev = 0.0
    for d in grid[1:]:
        if not ok(float(d)):
            return _boundary(ok, prev, float(d), DELAY_TOL), top
        prev = float(d)
    return math.inf, top


def gain_margins(spec: SampledSpec) -> tuple[float, float]:
    """``(lower, upper)`` factors on every law with ρ < 1 between them (0 / inf: none
    found in :data:`GAIN_SEARCH`); ``(1, 1)`` when unstable at 1."""

    def ok(g: float) -> bool:
        return radius(spec.with_gain(g)) <= 1.0 - STABLE_TOL

    if not ok(1.0):
        return 1.0, 1.0
    out = []
    for end in (GAIN_SEARCH[0], GAIN_SEARCH[1]):
        grid = np.geomspace(1.0, end, 13)[1:]
        found = math.inf if end > 1 else 0.0
        prev = 1.0
        for g in grid:
            if not ok(float(g)):
                lo = _boundary(
                    lambda x: ok(math.exp(x)), math.log(prev), math.log(float(g)), GAIN_TOL
                )
                found = math.exp(lo)
                break
            prev = float(g)
        out.append(found)
    return out[0], out[1]


# ------------------------------------------------------------------------- analysis
def _age_notes(config: Config, spec: SampledSpec) -> list[str]:
    notes = []
    timeout = config.comms.timeout
    lf = lift(spec, followers=True)
    t = lf.timing
    worst = 0.0
    for m, lk in enumerate(spec.links):
        if lk.beacon:
            d_b = beacon_steps(lk.delay, t)
            age = max(beacon_age(t, m, k, d_b) for k in range(t.steps)) * t.base
        else:
            age = lk.delay
        worst = max(worst, age)
    if timeout is not None and worst > timeout:
        notes.append(
            f"The held data reach an age of {worst:.4g} s in nominal operation, more than"
            f" comms.timeout = {timeout:g} s: the fallback would run at some ticks, which this"
            " analysis (CACC at every tick) does not model."
        )
    return notes


def sampled(config: Config, continuous_margin: float | None = None) -> SampledAnalysis:
    """Analyse the sampled loop of ``config`` (see the module docstring).

    ``continuous_margin`` [s] (the exact continuous delay margin) sets how far the delay
    scan looks: :data:`DELAY_SEARCH` times it, at least :data:`DELAY_SEARCH_MIN`.
    """
    spec = spec_of(config)
    lf = lift(spec)
    harm = sr.Harmonic.of(lf)
    rho = sr.spectral_radius(lift(spec, followers=True))
    stable = rho <= 1.0 - STABLE_TOL
    if stable:
        norms = sr.sampled_norms(harm)
        vehicles = tuple(
            SampledVehicle(
                index=i,
                position_ratio=RatioNorm(
                    f"P{i}/P{i - 1}",
                    float(norms.position.norm[i - 1]),
                    float(norms.position.omega[i - 1]),
                ),
                spacing_ratio=None
                if i < 2
                else RatioNorm(
                    f"E{i}/E{i - 1}",
                    float(norms.spacing.norm[i - 2]),
                    float(norms.spacing.omega[i - 2]),
                ),
            )
            for i in range(1, config.n)
        )
    else:  # an unstable loop has no steady response: the ratios are unbounded
        vehicles = tuple(
            SampledVehicle(
                index=i,
                position_ratio=RatioNorm(f"P{i}/P{i - 1}", math.inf, math.nan),
                spacing_ratio=None if i < 2 else RatioNorm(f"E{i}/E{i - 1}", math.inf, math.nan),
            )
            for i in range(1, config.n)
        )
    cm = (
        continuous_margin
        if continuous_margin is not None and math.isfinite(continuous_margin)
        else 0.0
    )
    margin, searched = delay_margin(
        spec, max(DELAY_SEARCH_MIN, DELAY_SEARCH * cm, 2 * spec.own_delay)
    )
    g_lo, g_hi = gain_margins(spec)
    notes = [
        "Sampled loop: the kernel's stages written as a periodic discrete-time system on a"
        f" {lf.timing.base:g} s grid, hyperperiod {lf.timing.hyperperiod:g} s; exact for the"
        " simulator without its limits, noise, jitter and losses.",
        "Ratios are those of the steady components at the leader's forcing frequency, for ω"
        f" up to π/T_H = {sr.nyquist(lf):.4g} rad/s.",
        "Jerk and acceleration limits, the speed governor and no-reverse rule are left out"
        " (a linear analysis); the jitter too: the delay is the nominal comms.delay.",
    ]
    notes += _age_notes(config, spec)
    if not math.isfinite(margin):
        notes.append(f"No destabilising uniform delay found up to {searched:.4g} s.")
    return SampledAnalysis(
        base_step=lf.timing.base,
        hyperperiod=lf.timing.hyperperiod,
        nyquist=sr.nyquist(lf),
        states=lf.layout.size,
        spectral_radius=rho,
        delay=config.delay,
        delay_margin=margin,
        delay_searched_to=searched,
        gain_margin_lower=g_lo,
        gain_margin_upper=g_hi,
        vehicles=vehicles,
        notes=tuple(notes),
    )


def sampled_or_reason(config: Config, continuous_margin: float | None) -> SampledAnalysis | str:
    """:func:`sampled`, or the one-line reason it does not apply to ``config``."""
    if not applies(config):
        return "no controller.rate or comms.rate: the continuous analysis is the loop simulated"
    try:
        return sampled(config, continuous_margin)
    except AnalysisError as exc:
        return str(exc)


def position_curves(config: Config, omega: np.ndarray) -> np.ndarray:
    """|P_i/P_{i-1}| of the sampled loop at ``omega`` [rad/s] (≤ π/T_H), shape (N-1, W)."""
    harm = sr.Harmonic.of(lift(spec_of(config)))
    out: np.ndarray = np.abs(sr.ratios(harm, omega).position).T
    return out


def with_sampled(report: AnalysisReport) -> AnalysisReport:
    """``report`` with its ``sampled`` and ``mean_square`` blocks: the analysis of the
    sampled loop when the config has rates, else the reason it does not apply."""
    from dataclasses import replace

    from platoonlab.analysis.mean_square import mean_square_or_reason
    from platoonlab.analysis.robust_delay import robust_delay_or_reason

    robust = robust_delay_or_reason(report.config, report.internally_stable, report.delay_margin)
    report = replace(report, robust_delay=robust)
    block = sampled_or_reason(report.config, report.delay_margin)
    if isinstance(block, str):
        return replace(report, sampled=block, mean_square=f"no sampled loop: {block}")
    return replace(report, sampled=block, mean_square=mean_square_or_reason(report.config))
