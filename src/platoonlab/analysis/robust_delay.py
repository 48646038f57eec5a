"""A sufficient test of internal stability for delays that vary arbitrarily in time.

The loop it closes, one block per time-varying delay of a law term (a link's packet age,
the controller's hold) and the operator bound γ of each, is
:mod:`platoonlab.analysis.robust_delay_loop`.

The test. Block k is the term ``q_k = c_k(s) P_{j_k}`` of follower ``i_k``'s law
(``c_k = B_ij`` delayed by Δ, or ``A_ij`` less the plant when undelayed); the law reads
``q_k`` at its nominal delay plus ``w_k = Φ_k(z_k)``, ``z_k = s e_k q_k`` (``e_k = e^{-sΔ}``
or 1). With ``M P = -E w`` (E puts w_k in row i_k) the uncertainty sees, at ω,

    T_kl = -s e_k c_k(jω) (M^{-1})_{j_k, i_l}

and the loop is L2 stable (so every spacing error stays bounded) if the constant-delay loop
is internally stable (exact, :mod:`platoonlab.analysis.platoon_stability`) and
``ρ(N Γ) < 1``, an upper bound of ``inf_D sup_ω σ̄(D T Γ D^{-1})`` with ``Γ`` the blocks'
γ, D constant diagonal and ``N`` the entries' peaks
(:mod:`platoonlab.analysis.robust_gain`). It is SUFFICIENT only: a failed test says nothing.
``certified_delta_max`` is the largest common upper bound Δ̄ of every follower
link's age at the ticks (each in ``[Δ_min, Δ̄]``, the hold as configured) that the test
certifies, by bisection (inf: up to ``searched_to``); ``certified_delta_max_uniform`` lets
the own delayed states vary too, the paper's uniform delay, and a constant delay being one
admissible variation, it lies below the exact constant-delay margin.

Left out: losses (with m lost packets in a row the age grows by m T_s; ``losses_tolerated``
says how many the certified Δ̄ absorbs), prediction of stale data, the timeout fallback,
limits and noise; dynamic laws (their coefficients filter after the delay).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from platoonlab.analysis.robust_delay_lifted import LiftedVerdict, lifted_verdict
from platoonlab.analysis.robust_delay_loop import Structure, peaks, small_gain, structure
from platoonlab.analysis.robust_gain import EntryPeaks
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

PASS_TOL = 1e-6  # the scaled gain must be <= 1 - PASS_TOL [-]
DELAY_TOL = 1e-3  # bisection tolerance of certified_delta_max [s]
SEARCH_TOP = 100.0  # largest Δ̄ searched when the exact margin is infinite [s]
METHOD = (
    "small gain with constant diagonal scaling; ||v -> v(t - τ(t)) - v(t - Δ)|| <= γ after"
    " d/dt (Kao and Rantzer 2007); sample-and-hold as a time-varying input delay"
)


@dataclass(frozen=True)
class RobustDelay:
    """The robust-delay verdict of one config (module docstring); sufficient only."""

    certified: bool
    gain: float  # ρ(N Γ) at the config's bounds, >= inf_D sup σ̄(D T Γ D^{-1}) [-]
    delay: float  # nominal Δ [s]
    delay_min: float  # [s]
    delay_max: float  # [s]: the largest age of a link, the beacon period included
    command_hold: float  # σ_max of the commands [s]
    certified_delta_max: float | None  # [s]; None: not even Δ̄ = Δ; inf: up to searched_to
    certified_delta_max_uniform: float | None  # the own states varying too [s]
    searched_to: float  # [s]
    delay_margin: float  # the exact constant (uniform) delay margin [s]
    send_period: float  # [s]; 0: no beacons
    nominal_stable: bool
    notes: tuple[str, ...]
    lifted: LiftedVerdict | str | None = None  # the discrete-time test, or why it is not run

    @property
    def losses_tolerated(self) -> int | None:
        """Packets lost in a row that the certified Δ̄ absorbs (each adds one beacon period
        to the age); None without beacons or certificate."""
        cert = self.certified_delta_max
        if cert is None or self.send_period <= 0 or not self.certified or math.isinf(cert):
            return None
        return max(0, math.floor((cert - self.delay_max) / self.send_period))

    def to_dict(self) -> dict[str, Any]:
        return {
            "applies": True,
            "certified": self.certified,
            "sufficient_only": True,
            "method": METHOD,
            "delta_min": self.delay_min,
            "delta_max": self.delay_max,
            "nominal_delay": self.delay,
            "command_hold": self.command_hold,
            "scaled_gain": _json(self.gain),
            "certified_delta_max": self._bound(self.certified_delta_max),
            "certified_delta_max_uniform": self._bound(self.certified_delta_max_uniform),
            "searched_to": self.searched_to,
            "certified_to_search_limit": self.certified_delta_max == math.inf,
            "exact_constant_delay_margin": _json(self.delay_margin),
            "losses_tolerated": self.losses_tolerated,
            "nominal_stable": self.nominal_stable,
            "notes": list(self.notes),
            **self._lifted_dict(),
        }

    def _bound(self, x: float | None) -> float | None:
        """A certified bound for JSON: null when nothing is certified, ``searched_to``
        when the whole search is (see ``certified_to_search_limit``)."""
        return self.searched_to if x == math.inf else x

    def _lifted_dict(self) -> dict[str, Any]:
        if self.lifted is None:
            return {}
        if isinstance(self.lifted, str):
            return {"lifted": {"applies": False, "reason": self.lifted}}
        return {"lifted": self.lifted.to_dict()}

    def summary(self) -> tuple[str, ...]:
        """The verdict in three lines of the text report (four with the lifted test),
        saying it is sufficient only."""
        verdict = "certified" if self.certified else "NOT certified, which proves nothing"
        lifted: tuple[str, ...] = ()
        if isinstance(self.lifted, LiftedVerdict):
            lv = self.lifted
            top = lv.certified_delta_max
            cert = "none" if top is None else f"{top:.4g} s"
            if top is not None and top >= lv.searched_to - 1e-12:
                cert = f">= {top:.4g} s (searched)"
            word = "certified" if lv.certified else "NOT certified"
            lifted = (
                f"  discrete-time (lifted) test: {word}, gain {_num(lv.gain)} vs 1,"
                f" largest certified link delay {cert}",
            )
        return (
            f"Time-varying delay (SUFFICIENT test only): {verdict}",
            f"  link ages in [{self.delay_min:.4g}, {self.delay_max:.4g}] s, command hold"
            f" < {self.command_hold:.4g} s: scaled small gain {_num(self.gain)} vs 1",
            f"  largest certified: links {self._text(self.certified_delta_max)},"
            f" all delays {self._text(self.certified_delta_max_uniform)};"
            f" exact constant-delay margin {_num(self.delay_margin)} s",
            *lifted,
        )

    def _text(self, x: float | None) -> str:
        if x is None:
            return "none"
        if x == math.inf:
            return f">= {self.searched_to:.4g} s (searched)"
        return f"{x:.4g} s"


def _num(x: float) -> str:
    return "inf" if math.isinf(x) else f"{x:.4g}"


def _json(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else x


def _passes(rho: float) -> bool:
    return rho <= 1.0 - PASS_TOL


def certified_bound(
    st: Structure, top: float, uniform: bool = False, cache: EntryPeaks | None = None
) -> float | None:
    """The largest Δ̄ in ``[max(Δ, Δ_min), top]`` [s] that :func:`small_gain` certifies for
    every follower link's age (and, ``uniform``, the own states') in ``[Δ_min, Δ̄]``, to
    :data:`DELAY_TOL`; inf when ``top`` passes, None when not even the lower end does."""
    sm = peaks(st) if cache is None else cache

    def ok(d: float) -> bool:
        return _passes(small_gain(st, d, uniform, sm))

    good = max(st.delay, st.delay_min)
    if not ok(good):
        return None
    bad = max(top, good + DELAY_TOL)
    if ok(bad):
        return math.inf
    while bad - good > DELAY_TOL:
        mid = 0.5 * (good + bad)
        if ok(mid):
            good = mid
        else:
            bad = mid
    return good


def robust_delay(
    config: Config, nominal_stable: bool, margin: float, lifted: bool = True
) -> RobustDelay:
    """The test for ``config``: ``nominal_stable`` is the exact constant-delay verdict and
    ``margin`` [s] the exact constant-delay margin (the bisection looks up to it).
    ``lifted``: also run the discrete-time test on a sampled loop
    (:mod:`platoonlab.analysis.robust_delay_lifted`); ``certified`` is this module's."""
    st = structure(config)
    notes = list(st.notes)
    top = margin if math.isfinite(margin) else SEARCH_TOP
    if nominal_stable:
        sm = peaks(st)
        g = small_gain(st, cache=sm)
        cert = certified_bound(st, top, cache=sm)
        uni = certified_bound(st, top, uniform=True, cache=sm) if st.own else cert
    else:
        g, cert, uni = math.inf, None, None
        notes.append("the constant-delay loop is unstable: nothing to certify")
    if cert is not None and math.isinf(cert):
        notes.append(
            f"every link age up to {top:.4g} s is certified: the links close no loop"
            " (predecessors only) or their loop gain stays small"
        )
    sampled = config.controller.rate is not None or st.send_period > config.sim.dt
    lifted_block: LiftedVerdict | str | None = None
    if sampled:
        notes.append(
            "sampled loop: its hold and beacon period enter this continuous-time test as"
            " time-varying delays (conservative); see also the lifted test"
        )
        if lifted:
            try:
                lifted_block = lifted_verdict(config)
            except AnalysisError as exc:
                lifted_block = str(exc)
    timeout = config.comms.timeout
    if timeout is not None and st.delay_max >= timeout:
        notes.append(
            f"ages reach {st.delay_max:.4g} s >= comms.timeout {timeout:g} s: the fallback"
            " would run, which the test (CACC at every tick) does not cover"
        )
    if config.comms.loss > 0 or any((ln.loss or 0) > 0 for ln in config.comms.links):
        notes.append(
            "losses are left out (see mean_square): each lost packet in a row adds one beacon"
            " period to the age"
        )
    certified = (
        nominal_stable and _passes(g) and not (timeout is not None and st.delay_max >= timeout)
    )
    return RobustDelay(
        certified=certified,
        gain=g,
        delay=st.delay,
        delay_min=st.delay_min,
        delay_max=st.delay_max,
        command_hold=st.hold,
        certified_delta_max=cert,
        certified_delta_max_uniform=uni,
        searched_to=top,
        delay_margin=margin,
        send_period=st.send_period,
        nominal_stable=nominal_stable,
        notes=tuple(notes),
        lifted=lifted_block,
    )


def robust_delay_or_reason(
    config: Config, nominal_stable: bool, margin: float
) -> RobustDelay | str:
    """:func:`robust_delay`, or the one-line reason it does not apply to ``config``."""
    try:
        return robust_delay(config, nominal_stable, margin)
    except AnalysisError as exc:
        return str(exc)
