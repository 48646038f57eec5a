"""The simulator's sampled loop as a periodic discrete-time linear system, by construction.

:func:`platoonlab.sim.kernel._run_one` steps every vehicle at ``dt`` through five stages;
with the jerk and acceleration limits, the speed governor, the no-reverse rule, sensor
noise, jitter and losses left out (a linear analysis: they are inactive in nominal
operation), each stage is linear and this module writes it as matrices.

Time grid. Every loop of the kernel ticks by :func:`platoonlab.step.stages.due`: at the
steps ``k_n = ceil(n P / dt - EPS)`` of its period ``P`` (``P / dt = p / q`` reduced;
``controller.rate``, ``lowlevel.rate`` when a controller rate is set, every link's
``comms.rate``; every step when unset). The tick pattern repeats after ``lcm(p)`` steps.
Between two ticks of any loop nothing the followers read changes but the plants, whose
input is held (ZOH), so the loop is written on the *base grid* ``T_b = b dt`` with ``b``
the gcd of all tick steps: the exact ZOH of the lag over ``T_b`` (:mod:`platoonlab.model.lag`)
composes the kernel's ``b`` steps of ``dt`` exactly. The system is periodic with ``L`` base
steps, the hyperperiod ``T_H = L T_b``.

State at the start of base step k (time ``t_k = k T_b``)::

    x_k = [ p_i, v_i, a_i (every vehicle) | u_ll,i (held low-level output, every vehicle)
          | u_hl,i (held high-level command, followers)
          | hist[m, i] = (p, v, a, u)(t_{k-m}), m = 1..H (u applied over step k-m)
          | rx[l] = (p, v, a, u) held by the receiver of link l ]

One base step, in the kernel's order (its step numbers):

1. the current sample of vehicle i is ``(p_i, v_i, a_i, u_ll,i)`` (``u_ll`` still the one
   applied over the previous step); ``hist[m]`` the older ones.
2. A link without beacons holds the sender's state at ``t_k - Δ``: with ``Δ = q T_b - s``
   (``q = ceil(Δ / T_b - EPS)``, ``0 <= s < T_b``) the sample of step ``k - q`` advanced by
   ``s`` with the sender's lag and the command held over that step (``delayed_into``;
   identical to the kernel's split of Δ over dt, since the command is constant over a base
   step). A beacon link sends ``(p, v, a, u_ll)`` at its send ticks; a packet sent at fine
   step ``k_s`` arrives at fine step ``k_s + D``, ``D = ceil(Δ / dt - EPS)`` (the kernel's
   ``arrival <= t + EPS dt``), so the receiver's copy is replaced at base step ``k`` by the
   packet of base step ``k - D_b``, ``D_b = ceil(D / b)``, when that step was a send tick
   (no interpolation: the packet carries the sampled state), and held otherwise.
3. At a controller tick each follower's command is its law's linearisation
   (:mod:`platoonlab.control.linearization`, static laws: ``den = 1``, constant
   coefficients) on its view: the own ``p, v, a`` delayed by ``comms.delay`` like a
   continuous link when ``controller.delay_own_state`` (else current), the own ``u`` the
   held ``u_hl``; a neighbour's entries from ``rx``, extrapolated with ``comms.stale =
   "predict"`` over ``max(age - horizon, 0)`` where ``age`` is Δ on a continuous link and
   the time since the held packet was sent on a beacon link; the range sensor's gap and
   gap rate current. A multiplier ``gain`` scales every law (gain margins). The leader's
   command is the profile ``w_k = u_0(t_k)`` at every step.
4. At a low-level tick ``u_ll = u_hl`` (no limits).
5. Each plant advances over ``T_b`` under ``u_ll``; ``hist`` shifts in the current sample
   with the applied command.

So ``x_{k+1} = A_{k mod L} x_k + B_{k mod L} w_k``. The leader's entries (its plant, its
``u_ll`` and its history) form an autonomous block driven by ``w`` alone; the rest is the
followers' block, whose monodromy decides internal stability.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from fractions import Fraction

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.laws import linearization
from platoonlab.comms import channel
from platoonlab.config import Config
from platoonlab.control.linearization import SIGNALS, Linearization
from platoonlab.errors import AnalysisError
from platoonlab.model.lag import coefficient_vector
from platoonlab.step.stages import EPS

F = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]

MAX_DENOMINATOR = 1000
"""Largest denominator of a period in units of dt that the tick pattern is built for."""
MAX_PERIOD_STEPS = 20_000
"""Most dt steps of one hyperperiod of the tick patterns [-]."""
MAX_STATES = 6000
"""Most entries of the lifted state (the history grows like Δ / T_b) [-]."""


@dataclass(frozen=True)
class LinkSpec:
    """One directed link ``sender -> receiver`` as the sampled analysis sees it."""

    sender: int
    receiver: int
    delay: float  # Δ of the link [s] (its jitter is not part of the linear analysis)
    beacon: bool
    period: float  # beacon period [s] (0 for a continuous link)
    loss: float  # Bernoulli loss probability per packet (per dt step on a continuous link)


@dataclass(frozen=True)
class SampledSpec:
    """Everything the lifted loop depends on, taken once from a config.

    ``rows[i]`` is follower i's linearisation as constants per signal and vehicle; the
    leader has none. Units: s, s^-1 gains of the linearisation as given by the law.
    """

    n: int
    tau: tuple[float, ...]
    headway: tuple[float, ...]
    dt: float
    ctrl_period: float  # 0: every step
    ll_period: float  # 0: every step
    own_delay: float  # [s]
    delay_own: bool
    predict: bool
    links: tuple[LinkSpec, ...]  # sorted by receiver, as the kernel's
    rows: tuple[dict[str, dict[int, float]], ...]  # index i-1: follower i's coefficients
    gain: float = 1.0

    def with_delay(self, delay: float) -> SampledSpec:
        """The same loop with the uniform delay ``delay`` on every link and the own states."""
        return replace(
            self, own_delay=delay, links=tuple(replace(lk, delay=delay) for lk in self.links)
        )

    def with_gain(self, gain: float) -> SampledSpec:
        """The same loop with every law multiplied by ``gain``."""
        return replace(self, gain=gain)

    def with_loss(self, loss: float) -> SampledSpec:
        """The same loop with loss probability ``loss`` on every link."""
        return replace(self, links=tuple(replace(lk, loss=loss) for lk in self.links))


def _constant(poly: tuple[float, ...], what: str) -> float:
    if len(poly) > 1:
        raise AnalysisError(
            f"{what}: the sampled analysis needs a static law (constant coefficients);"
            " this one has dynamics in s, whose discrete form the linearisation does not give"
        )
    return poly[0] if poly else 0.0


def constant_row(lin: Linearization, i: int, kind: str) -> dict[str, dict[int, float]]:
    where = f"controller.kind: {kind!r} (vehicle {i})"
    if lin.den != (1.0,):
        den = _constant(lin.den, where)
        if den == 0.0:
            raise AnalysisError(f"{where}: den(s) is zero")
    else:
        den = 1.0
    out: dict[str, dict[int, float]] = {}
    for sig in SIGNALS:
        out[sig] = {j: _constant(c, where) / den for j, c in lin.signal(sig).items()}
    out["gap"] = {0: _constant(lin.gap, where) / den}
    out["gap_rate"] = {0: _constant(lin.gap_rate, where) / den}
    return out


def spec_of(config: Config) -> SampledSpec:
    """The :class:`SampledSpec` of ``config`` (raises :class:`AnalysisError` for a law with
    internal dynamics: its discrete update is not what its linearisation describes)."""
    topo = config.topology
    links_ij = tuple((j, i) for i in range(topo.vehicles) for j in topo.neighbors[i])
    rows = channel.link_table(config.comms, links_ij, config.sim.dt)
    col = channel.COL
    links = tuple(
        LinkSpec(
            sender=j,
            receiver=i,
            delay=float(row[col["delay"]]),
            beacon=bool(row[col["beacon"]] != 0.0),
            period=float(row[col["period"]]),
            loss=float(row[col["loss"]]),
        )
        for (j, i), row in zip(links_ij, rows, strict=True)
    )
    rate = config.controller.rate
    return SampledSpec(
        n=config.n,
        tau=tuple(float(v.tau) for v in config.vehicles),
        headway=tuple(float(v.headway) for v in config.vehicles),
        dt=float(config.sim.dt),
        ctrl_period=1.0 / rate if rate else 0.0,
        ll_period=1.0 / config.lowlevel.rate if rate else 0.0,
        own_delay=float(config.comms.delay),
        delay_own=bool(config.controller.delay_own_state),
        predict=config.comms.stale == "predict",
        links=links,
        rows=tuple(
            constant_row(linearization(config, i), i, config.controller.kind)
            for i in range(1, config.n)
        ),
    )


# ----------------------------------------------------------------------------- timing
def _steps(period: float, dt: float, what: str) -> Fraction:
    """``period / dt`` as a fraction p/q (1 for 'every step')."""
    if period <= 0.0:
        return Fraction(1)
    x = period / dt
    frac = Fraction(x).limit_denominator(MAX_DENOMINATOR)
    if abs(float(frac) - x) > 1e-9 * max(1.0, x):
        raise AnalysisError(
            f"{what}: period / sim.dt = {x:.12g} is not a ratio of small integers; the"
            " sampled analysis needs a periodic tick pattern"
        )
    return frac


def _ticks(steps: Fraction, span: int) -> B:
    """Tick flags over ``span`` dt steps of a loop whose period is ``steps`` dt steps."""
    out = np.zeros(span, dtype=np.bool_)
    n = 0
    while True:
        k = math.ceil(float(n * steps) - EPS)
        if k >= span:
            return out
        out[k] = True
        n += 1


@dataclass(frozen=True)
class Timing:
    """Tick patterns on the base grid: ``L`` base steps of ``base = b dt`` seconds."""

    dt: float
    b: int  # dt steps per base step
    steps: int  # L: base steps per hyperperiod
    ctrl: B  # (L,)
    ll: B  # (L,)
    send: tuple[B, ...]  # per link (L,); all True for a continuous link

    @property
    def base(self) -> float:
        """The base step T_b [s]."""
        return self.b * self.dt

    @property
    def hyperperiod(self) -> float:
        """T_H = L T_b [s]."""
        return self.steps * self.base


def timing(spec: SampledSpec, *, fine_links: bool = False, followers: bool = False) -> Timing:
    """The tick patterns of ``spec``; ``fine_links`` forces the base step to dt when a
    continuous link is lossy (its loss is drawn at every dt step).

    ``followers``: the pattern for the followers' block only (internal stability). When
    every controller tick is a low-level tick (a controller period that is a multiple of
    the low-level one), a follower's ``u_ll`` takes its new command at the controller tick
    and holds it until the next one, so the low-level ticks in between change nothing the
    followers' block sees and the base step can be the controller's (fewer history states).
    """
    dt = spec.dt
    ctrl_steps = _steps(spec.ctrl_period, dt, "controller.rate")
    ll_steps = _steps(spec.ll_period, dt, "lowlevel.rate")
    if followers and (ctrl_steps / ll_steps).denominator == 1:
        ll_steps = ctrl_steps
    loops = [(ctrl_steps, "ctrl"), (ll_steps, "ll")]
    for m, lk in enumerate(spec.links):
        if lk.beacon:
            loops.append(
                (_steps(lk.period, dt, f"comms rate of link {lk.sender}->{lk.receiver}"), str(m))
            )
    span = 1
    for frac, _ in loops:
        span = span * frac.numerator // math.gcd(span, frac.numerator)
    if span > MAX_PERIOD_STEPS:
        raise AnalysisError(
            f"the rates' tick patterns repeat only after {span} steps of sim.dt (at most"
            f" {MAX_PERIOD_STEPS}): choose rates whose periods are commensurate with sim.dt"
        )
    flags = {name: _ticks(frac, span) for frac, name in loops}
    b = span
    for f in flags.values():
        for k in np.flatnonzero(f):
            b = math.gcd(b, int(k))
    if fine_links and any(not lk.beacon and lk.loss > 0 for lk in spec.links):
        b = 1
    b = max(b, 1)
    base_steps = span // b

    def coarse(f: B) -> B:
        return f.reshape(base_steps, b)[:, 0].copy()

    send = tuple(
        coarse(flags[str(m)]) if lk.beacon else np.ones(base_steps, dtype=np.bool_)
        for m, lk in enumerate(spec.links)
    )
    return Timing(
        dt=dt, b=b, steps=base_steps, ctrl=coarse(flags["ctrl"]), ll=coarse(flags["ll"]), send=send
    )


def split_delay(delay: float, base: float) -> tuple[int, float]:
    """``Δ = q T_b - s`` with ``q = ceil(Δ / T_b - EPS)`` and ``0 <= s < T_b``."""
    q = max(0, math.ceil(delay / base - EPS))
    return q, max(q * base - delay, 0.0)


def beacon_steps(delay: float, t: Timing) -> int:
    """``D_b``: base steps from a beacon's send tick to its first use (see the docstring)."""
    fine = max(0, math.ceil(delay / t.dt - EPS))
    return -(-fine // t.b)


# ----------------------------------------------------------------------------- lifting
@dataclass(frozen=True)
class Layout:
    """Indices of the lifted state (see the module docstring)."""

    n: int  # vehicles
    links: int
    hist: int  # H: history samples kept

    @property
    def size(self) -> int:
        return 3 * self.n + self.n + (self.n - 1) + 4 * self.hist * self.n + 4 * self.links

    def plant(self, i: int, c: int) -> int:
        """p, v, a (c = 0, 1, 2) of vehicle i."""
        return 3 * i + c

    def ull(self, i: int) -> int:
        return 3 * self.n + i

    def uhl(self, i: int) -> int:
        """Follower i's held command (i >= 1)."""
        return 4 * self.n + i - 1

    def hist_at(self, m: int, i: int, c: int) -> int:
        """Sample ``m`` (1..H) back of vehicle i, entry c of (p, v, a, u)."""
        return 5 * self.n - 1 + 4 * ((m - 1) * self.n + i) + c

    def rx(self, lk: int, c: int) -> int:
        return 5 * self.n - 1 + 4 * self.hist * self.n + 4 * lk + c

    def leader_block(self) -> npt.NDArray[np.int64]:
        """The leader's entries: its plant, u_ll and history (autonomous, driven by w)."""
        idx = [self.plant(0, c) for c in range(3)] + [self.ull(0)]
        idx += [self.hist_at(m, 0, c) for m in range(1, self.hist + 1) for c in range(4)]
        return np.array(sorted(idx), dtype=np.int64)

    def follower_block(self) -> npt.NDArray[np.int64]:
        lead = set(self.leader_block().tolist())
        return np.array([k for k in range(self.size) if k not in lead], dtype=np.int64)


@dataclass(frozen=True)
class Lifted:
    """``x_{k+1} = a[k mod L] x_k + b[k mod L] w_k`` and the outputs ``y_k = c x_k``.

    Outputs: rows 0..N-1 the positions p_i, rows N..2N-2 the spacing errors
    ``e_i = p_{i-1} - p_i - h_i v_i`` of followers 1..N-1 (constants dropped).
    """

    spec: SampledSpec
    timing: Timing
    layout: Layout
    a: F  # (L, n, n)
    b: F  # (L, n)
    c: F  # (2N - 1, n)


def history_needed(spec: SampledSpec, t: Timing) -> int:
    """H: the oldest sample any read of ``spec`` needs, in base steps (at least 1)."""
    need = [1]
    if spec.delay_own:
        need.append(split_delay(spec.own_delay, t.base)[0])
    for lk in spec.links:
        if lk.beacon:
            need.append(beacon_steps(lk.delay, t) + 1)
        else:
            need.append(split_delay(lk.delay, t.base)[0])
    return max(need)


def beacon_age(t: Timing, lk: int, phase: int, d_b: int) -> int:
    """Base steps since the held packet of beacon link ``lk`` was sent, at ``phase``
    without losses: the smallest ``m >= D_b`` with a send tick at ``phase - m``."""
    send = t.send[lk]
    for m in range(d_b, d_b + t.steps + 1):
        if send[(phase - m) % t.steps]:
            return m
    raise AnalysisError(f"link {lk}: no send tick in a hyperperiod")  # pragma: no cover


def arrivals(spec: SampledSpec, t: Timing, phase: int) -> B:
    """Which links may update their held copy at ``phase`` (a packet or a sample due)."""
    out = np.zeros(len(spec.links), dtype=np.bool_)
    for m, lk in enumerate(spec.links):
        if lk.beacon:
            out[m] = bool(t.send[m][(phase - beacon_steps(lk.delay, t)) % t.steps])
        else:
            out[m] = True
    return out


def step_matrices(
    spec: SampledSpec,
    t: Timing,
    lay: Layout,
    phase: int,
    received: B | None = None,
    *,
    ages: Sequence[float] | None = None,
    stale: Sequence[bool] | None = None,
    fallback: Sequence[dict[str, dict[int, float]]] | None = None,
) -> tuple[F, F]:
    """``(A, b)`` of base step ``phase``; ``received[l]`` false drops link l's update
    (a lost packet: the receiver holds its copy). Default: every due update arrives.

    For the timeout and prediction analysis (:mod:`~platoonlab.analysis.mean_square_age`):
    ``ages[l]`` [s] replaces the loss-free age of link l's held copy (prediction horizon);
    ``stale[i]`` puts follower i at a controller tick in its ``fallback[i - 1]`` law
    (coefficients as :attr:`SampledSpec.rows`) on its current own state, held command and
    range sensor only, as :func:`platoonlab.step.stages.command` does."""
    n, nx = spec.n, lay.size
    base = t.base
    due = arrivals(spec, t, phase)
    got = due if received is None else due & received

    def unit(k: int) -> F:
        r = np.zeros(nx + 1)
        r[k] = 1.0
        return r

    w = np.zeros(nx + 1)
    w[nx] = 1.0

    def sample(i: int, m: int) -> list[F]:
        if m == 0:
            return [
                unit(lay.plant(i, 0)),
                unit(lay.plant(i, 1)),
                unit(lay.plant(i, 2)),
                unit(lay.ull(i)),
            ]
        return [unit(lay.hist_at(m, i, c)) for c in range(4)]

    def delayed(i: int, delay: float) -> list[F]:
        q, s = split_delay(delay, base)
        hp, hv, ha, hu = sample(i, q)
        c = coefficient_vector(spec.tau[i], s)
        return [
            hp + c[4] * hv + c[5] * ha + c[6] * hu,
            hv + c[2] * ha + c[3] * hu,
            c[0] * ha + c[1] * hu,
            hu,
        ]

    rx_new: list[list[F]] = []
    age: list[float] = []
    for m, lk in enumerate(spec.links):
        old = [unit(lay.rx(m, c)) for c in range(4)]
        if lk.beacon:
            d_b = beacon_steps(lk.delay, t)
            if got[m]:
                smp = sample(lk.sender, d_b)
                rx_new.append([smp[0], smp[1], smp[2], sample(lk.sender, d_b + 1)[3]])
            else:
                rx_new.append(old)
            age.append(beacon_age(t, m, phase, d_b) * base)
        else:
            rx_new.append(delayed(lk.sender, lk.delay) if got[m] else old)
            age.append(lk.delay)
        if ages is not None:
            age[m] = float(ages[m])
    horizon = spec.own_delay if spec.delay_own else 0.0

    uhl_new: dict[int, F] = {0: w}
    for i in range(1, n):
        if not t.ctrl[phase]:
            uhl_new[i] = unit(lay.uhl(i))
            continue
        if stale is not None and stale[i]:
            if fallback is None:
                raise AnalysisError(f"vehicle {i}: stale view without a fallback law")
            now = sample(i, 0)
            fview = [now[0], now[1], now[2], unit(lay.uhl(i))]
            fb = fallback[i - 1]
            cmd = np.zeros(nx + 1)
            for c, sig in enumerate(SIGNALS):
                for j, k in fb[sig].items():
                    if j != i:
                        raise AnalysisError(
                            f"vehicle {i}: its fallback law reads vehicle {j}; with stale data"
                            " it has only its own sensors and the range sensor"
                        )
                    cmd += k * fview[c]
            cmd += fb["gap"][0] * (unit(lay.plant(i - 1, 0)) - unit(lay.plant(i, 0)))
            cmd += fb["gap_rate"][0] * (unit(lay.plant(i - 1, 1)) - unit(lay.plant(i, 1)))
            uhl_new[i] = spec.gain * cmd
            continue
        own = delayed(i, spec.own_delay) if spec.delay_own else sample(i, 0)
        view: dict[int, list[F]] = {i: [own[0], own[1], own[2], unit(lay.uhl(i))]}
        for m, lk in enumerate(spec.links):
            if lk.receiver != i:
                continue
            rp, rv, ra, ru = rx_new[m]
            if spec.predict:
                h = max(age[m] - horizon, 0.0)
                rp, rv = rp + h * rv + 0.5 * h * h * ra, rv + h * ra
            view[lk.sender] = [rp, rv, ra, ru]
        coefs = spec.rows[i - 1]
        cmd = np.zeros(nx + 1)
        for c, sig in enumerate(SIGNALS):
            for j, k in coefs[sig].items():
                if j not in view:
                    raise AnalysisError(f"vehicle {i}: its law reads vehicle {j}, not a neighbour")
                cmd += k * view[j][c]
        gap = unit(lay.plant(i - 1, 0)) - unit(lay.plant(i, 0))
        rate = unit(lay.plant(i - 1, 1)) - unit(lay.plant(i, 1))
        cmd += coefs["gap"][0] * gap + coefs["gap_rate"][0] * rate
        uhl_new[i] = spec.gain * cmd
    ull_new = {i: uhl_new[i] if t.ll[phase] else unit(lay.ull(i)) for i in range(n)}

    nxt = np.zeros((nx, nx + 1))
    for i in range(n):
        zoh = coefficient_vector(spec.tau[i], base)
        p, v, a = (unit(lay.plant(i, k)) for k in range(3))
        u = ull_new[i]
        nxt[lay.plant(i, 0)] = p + zoh[4] * v + zoh[5] * a + zoh[6] * u
        nxt[lay.plant(i, 1)] = v + zoh[2] * a + zoh[3] * u
        nxt[lay.plant(i, 2)] = zoh[0] * a + zoh[1] * u
        nxt[lay.ull(i)] = u
        if i >= 1:
            nxt[lay.uhl(i)] = uhl_new[i]
        for k, row in enumerate((p, v, a, u)):
            nxt[lay.hist_at(1, i, k)] = row
        for m in range(2, lay.hist + 1):
            for k in range(4):
                nxt[lay.hist_at(m, i, k)] = unit(lay.hist_at(m - 1, i, k))
    for m in range(len(spec.links)):
        for k in range(4):
            nxt[lay.rx(m, k)] = rx_new[m][k]
    return nxt[:, :nx].copy(), nxt[:, nx].copy()


def lift(spec: SampledSpec, *, fine_links: bool = False, followers: bool = False) -> Lifted:
    """The periodic system of ``spec`` over one hyperperiod (see the module docstring);
    ``followers``: on the followers' coarser grid (:func:`timing`), for stability only."""
    t = timing(spec, fine_links=fine_links, followers=followers)
    lay = Layout(n=spec.n, links=len(spec.links), hist=history_needed(spec, t))
    if lay.size > MAX_STATES:
        raise AnalysisError(
            f"the sampled loop needs {lay.size} states (a history of {lay.hist} base steps"
            f" of {t.base:g} s), more than {MAX_STATES}: the delay is too long for the rates"
        )
    mats = [step_matrices(spec, t, lay, k) for k in range(t.steps)]
    c = np.zeros((2 * spec.n - 1, lay.size))
    for i in range(spec.n):
        c[i, lay.plant(i, 0)] = 1.0
    for i in range(1, spec.n):
        r = spec.n + i - 1
        c[r, lay.plant(i - 1, 0)] = 1.0
        c[r, lay.plant(i, 0)] -= 1.0
        c[r, lay.plant(i, 1)] -= spec.headway[i]
    return Lifted(
        spec=spec,
        timing=t,
        layout=lay,
        a=np.stack([m[0] for m in mats]),
        b=np.stack([m[1] for m in mats]),
        c=c,
    )
