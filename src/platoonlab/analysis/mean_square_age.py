"""Mean-square stability with the timeout fallback and/or prediction of stale data.

With ``comms.timeout`` a follower whose held copy of any neighbour is older than the
timeout runs the ``[fallback]`` law on its own sensors and the range sensor
(:func:`platoonlab.step.stages.command`); with ``comms.stale = "predict"`` the held copy
is extrapolated over its age (:func:`platoonlab.step.stages.neighbour_view`). Both make
the law depend on each link's *age*, which Bernoulli loss turns into a Markov chain: the
mode of link l is ``a_l``, the losses in a row since the packet it holds arrived
(``a_l = 0``: the newest due packet arrived). At a step where a packet of link l is due it
arrives with probability ``1 - q_l`` (``a_l -> 0``) or is lost (``a_l -> min(a_l + 1,
K_l)``); elsewhere ``a_l`` stays. The held copy is then ``a_l`` packets old: on a beacon
link its age is the time since the send tick of the ``(a_l + 1)``-th most recent packet due
(:func:`~platoonlab.analysis.sampled_model.beacon_age` for ``a_l = 0``), on a continuous
link ``Δ + a_l T_b``. ``K_l`` is the first count whose age exceeds the timeout at every
controller tick: from there on the receiver is in its fallback, which reads no neighbour,
so the cap is exact; a link without loss keeps ``a_l = 0`` (``K_l = 0``).

Given the mode after step k's arrivals ``a'``, the step is one matrix ``A_k(a')``
(:func:`~platoonlab.analysis.sampled_model.step_matrices`: link l updated iff it is due
and ``a'_l = 0``, the views' ages from ``a'``, follower i stale at a controller tick iff
an age into i exceeds the timeout). With the mode-conditioned second moments
``X_k^a = E[x_k x_k^T 1{a_{k-1}' = a}]`` (Costa, Fragoso and Marques, "Discrete-Time
Markov Jump Linear Systems", Springer 2005, ch. 3, eq. 3.8)::

    X_{k+1}^{a'} = A_k(a') ( Σ_a T_k(a, a') X_k^a ) A_k(a')^T

with ``T_k`` the product of the per-link transitions of the links due at step k, and the
loop is mean-square stable iff the spectral radius ρ₂ of the composed operator over one
hyperperiod is below 1 (ibid., Theorem 3.9).

Structure. The joint chain has ``Π (K_l + 1)`` modes (6^5 on the paper's platform), too
many to carry whole; but a predecessor-only loop is block-triangular for every mode. The
strongly connected components of the union of the steps' sparsity patterns (every link
updated or held, every follower stale or not, the ages loss-free or capped) order the
state block-triangularly for every mode; ρ₂ is the largest over the components of the
operator restricted to one component with the chains of the links that reach it only
(those whose held copy or whose receiver's command lies in it): the other links' chains
are independent of them and only drive it from upstream, which cannot change its radius
(the same argument as the Bernoulli case in :mod:`~platoonlab.analysis.mean_square`).
A bidirectional topology (BD, BDL) is one component with every link's chain; at most
:data:`MAX_MODES` modes per component are analysed, more is refused with that reason.

Left out: the mean-square string gains with a timeout (only stability is given here);
prediction without a timeout (the horizon grows without bound with the losses in a row,
so the chain is infinite); Gilbert–Elliott loss together with either.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import LinearOperator

from platoonlab.analysis.mean_square import (
    STABLE_TOL,
    operator_radius,
    scan_margin,
)
from platoonlab.analysis.sampled_model import (
    Layout,
    SampledSpec,
    Timing,
    arrivals,
    beacon_steps,
    history_needed,
    spec_of,
    step_matrices,
    timing,
)
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

F = npt.NDArray[np.float64]
Rows = dict[str, dict[int, float]]

MAX_MODES = 512
"""Most joint age modes of one strongly connected component analysed [-]."""
MAX_UNKNOWNS = 600_000
"""Most unknowns (modes x states²) of one component's second-moment operator [-]."""
DENSE_BELOW = 400
"""Operators with fewer unknowns are built as dense matrices (exact eigenvalues) [-]."""
AGE_EPS = 1e-9
"""Relative slack of ``age > timeout``: a tie counts as fresh, as the kernel's ``age <=
timeout`` does up to rounding [-]."""


def fallback_rows(config: Config) -> tuple[Rows, ...]:
    """Every follower's ``[fallback]`` law as constants per signal (as the spec's rows)."""
    from platoonlab.analysis.sampled_model import constant_row

    cls = config.fallback_cls
    if not callable(getattr(cls, "linearize", None)):
        raise AnalysisError(
            f"fallback.kind: {config.raw.fallback.kind!r} offers no linearisation, so the timeout"
            " fallback cannot be analysed"
        )
    out = []
    for i in range(1, config.n):
        where = f"fallback.kind: {config.raw.fallback.kind!r}.linearize (vehicle {i})"
        try:
            lin = cls.linearize(config.fallback_gains, config.vehicles[i], config)
        except (ValueError, TypeError, ArithmeticError) as exc:
            raise AnalysisError(f"{where} failed: {exc}") from None
        out.append(constant_row(lin, i, config.raw.fallback.kind))
    return tuple(out)


@dataclass(frozen=True)
class AgeModel:
    """What the age chain needs besides the spec: the timeout [s] and the fallback law."""

    spec: SampledSpec
    timeout: float | None
    fallback: tuple[Rows, ...]


def age_model(config: Config) -> AgeModel:
    """The :class:`AgeModel` of ``config`` (raises :class:`AnalysisError` when it does not
    apply)."""
    spec = spec_of(config)
    timeout = config.comms.timeout
    if timeout is None and not spec.predict:
        raise AnalysisError("neither comms.timeout nor comms.stale = 'predict': no age chain")
    if timeout is None and any(lk.loss > 0 for lk in spec.links):
        raise AnalysisError(
            'comms.stale = "predict" without comms.timeout: the prediction horizon grows'
            " without bound with the losses in a row, so the age chain is infinite"
        )
    fb = fallback_rows(config) if timeout is not None else ()
    return AgeModel(spec=spec, timeout=None if timeout is None else float(timeout), fallback=fb)


def link_age(spec: SampledSpec, t: Timing, lk: int, phase: int, count: int) -> float:
    """Age [s] at ``phase`` of link ``lk``'s held copy after ``count`` losses in a row."""
    link = spec.links[lk]
    if not link.beacon:
        return link.delay + count * t.base
    send = t.send[lk]
    d_b = beacon_steps(link.delay, t)
    seen = -1
    m = d_b
    while True:
        if send[(phase - m) % t.steps]:
            seen += 1
            if seen == count:
                return m * t.base
        m += 1


def _stale(model: AgeModel, age: float) -> bool:
    to = model.timeout
    return to is not None and age > to * (1.0 + AGE_EPS) + AGE_EPS


def caps(model: AgeModel, t: Timing, loss: npt.ArrayLike) -> tuple[int, ...]:
    """``K_l``: 0 for a link without loss, else the first count stale at every tick."""
    q = np.asarray(loss, dtype=np.float64)
    spec = model.spec
    out = []
    ticks = np.flatnonzero(t.ctrl)
    for lk in range(len(spec.links)):
        if q[lk] <= 0.0:
            out.append(0)
            continue
        if model.timeout is None:  # pragma: no cover - refused by age_model
            raise AnalysisError("prediction without a timeout has no finite age chain")
        k = 0
        while not all(_stale(model, link_age(spec, t, lk, int(p), k)) for p in ticks):
            k += 1
        out.append(k)
    return tuple(out)


@dataclass(frozen=True)
class Component:
    """One strongly connected block of the state and the links whose chains reach it."""

    index: npt.NDArray[np.int64]
    links: tuple[int, ...]
    caps: tuple[int, ...]
    mats: tuple[F, ...] = ()  # per phase, (modes, size, size): A(a') on the block

    @property
    def modes(self) -> int:
        return math.prod(k + 1 for k in self.caps)


@dataclass(frozen=True)
class AgeSystem:
    """The followers' block of the lifted loop with its per-mode step matrices."""

    model: AgeModel
    timing: Timing
    layout: Layout
    caps: tuple[int, ...]
    components: tuple[Component, ...]


def _matrix(model: AgeModel, t: Timing, lay: Layout, phase: int, counts: dict[int, int]) -> F:
    """``A_phase(a')`` on the whole lifted state; links not in ``counts`` at ``a' = 0``."""
    spec = model.spec
    nl = len(spec.links)
    cnt = [counts.get(m, 0) for m in range(nl)]
    due = arrivals(spec, t, phase)
    received = due & (np.asarray(cnt) == 0)
    ages = [link_age(spec, t, m, phase, cnt[m]) for m in range(nl)]
    stale = [False] * spec.n
    if model.timeout is not None and t.ctrl[phase]:
        for m, lk in enumerate(spec.links):
            if _stale(model, ages[m]):
                stale[lk.receiver] = True
    return step_matrices(
        spec, t, lay, phase, received=received, ages=ages, stale=stale, fallback=model.fallback
    )[0]


def _reach(
    model: AgeModel, t: Timing, lay: Layout, kcap: tuple[int, ...]
) -> tuple[F, dict[tuple[int, int, int], F], list[F]]:
    """``(pattern, single, base)``: the union of the steps' sparsity patterns, the step
    with only link m at count k (``single[phase, m, k]``) and with every count 0."""
    nl = len(model.spec.links)
    out = np.zeros((lay.size, lay.size), dtype=np.bool_)
    single: dict[tuple[int, int, int], F] = {}
    base = []
    for phase in range(t.steps):
        a0 = _matrix(model, t, lay, phase, {})
        base.append(a0)
        out |= a0 != 0.0
        # every lossy link held and stale at once, then each alone at each count (held
        # while the others arrive; its ages one by one)
        out |= _matrix(model, t, lay, phase, {m: kcap[m] for m in range(nl)}) != 0.0
        for m in range(nl):
            for k in range(1, kcap[m] + 1):
                a = _matrix(model, t, lay, phase, {m: k})
                single[phase, m, k] = a
                out |= a != 0.0
    return out.astype(np.float64), single, base


def age_system(model: AgeModel, lossy: npt.ArrayLike) -> AgeSystem:
    """The :class:`AgeSystem` of ``model`` when the links flagged in ``lossy`` lose
    packets (the modes and the step matrices do not depend on how often)."""
    spec = model.spec
    flags = np.asarray(lossy, dtype=np.float64)
    # a lossy continuous link draws its loss at every dt step: the grid must be dt
    grid = replace(
        spec,
        links=tuple(replace(lk, loss=float(f)) for lk, f in zip(spec.links, flags, strict=True)),
    )
    t = timing(grid, fine_links=True, followers=True)
    lay = Layout(n=spec.n, links=len(spec.links), hist=history_needed(spec, t))
    fol = lay.follower_block()
    kcap = caps(model, t, flags)
    pattern, single, base = _reach(model, t, lay, kcap)
    pat = pattern[np.ix_(fol, fol)]
    count, labels = connected_components(csr_matrix(pat), directed=True, connection="strong")
    comps = []
    for c in range(count):
        idx = np.flatnonzero(labels == c)
        if idx.size == 1 and pat[idx[0], idx[0]] == 0.0:
            continue  # no cycle through it: contributes nothing to the radius
        glob = fol[idx]
        ix = np.ix_(glob, glob)
        reach = tuple(
            m
            for m in range(len(spec.links))
            if kcap[m] > 0
            and any(
                np.any(single[p, m, k][ix] != base[p][ix])
                for p in range(t.steps)
                for k in range(1, kcap[m] + 1)
            )
        )
        comp = Component(index=glob, links=reach, caps=tuple(kcap[m] for m in reach))
        if comp.modes > MAX_MODES or comp.modes * idx.size**2 > MAX_UNKNOWNS:
            raise AnalysisError(
                f"the age chain of {len(reach)} coupled lossy link(s) has {comp.modes} modes"
                f" on a block of {idx.size} states, more than analysed ({MAX_MODES} modes,"
                f" {MAX_UNKNOWNS} unknowns): shorten comms.timeout or use fewer links"
            )
        mats = []
        for phase in range(t.steps):
            shape = tuple(k + 1 for k in comp.caps)
            stack = np.empty((comp.modes, idx.size, idx.size))
            for s, counts in enumerate(np.ndindex(*shape)):
                cnt = dict(zip(reach, counts, strict=True))
                stack[s] = _matrix(model, t, lay, phase, cnt)[ix]
            mats.append(stack)
        comps.append(replace(comp, mats=tuple(mats)))
    return AgeSystem(model=model, timing=t, layout=lay, caps=kcap, components=tuple(comps))


def component_map(ags: AgeSystem, comp: Component, loss: npt.ArrayLike) -> LinearOperator:
    """The second-moment operator of ``comp`` over one hyperperiod, on ``(X^a)_a``, with
    loss probability ``loss[l]`` per packet."""
    q = np.asarray(loss, dtype=np.float64)
    t = ags.timing
    shape = tuple(k + 1 for k in comp.caps)
    modes = comp.modes
    size = comp.index.size
    plan = []
    for phase in range(t.steps):
        due = arrivals(ags.model.spec, t, phase)
        moves = []
        for ax, m in enumerate(comp.links):
            if due[m]:
                k = comp.caps[ax]
                trans = np.zeros((k + 1, k + 1))
                trans[:, 0] = 1.0 - q[m]
                for a in range(k + 1):
                    trans[a, min(a + 1, k)] += q[m]
                moves.append((ax, trans))
        plan.append((comp.mats[phase], moves))

    def apply(vec: npt.NDArray[Any]) -> npt.NDArray[Any]:
        x = np.asarray(vec).reshape(modes, size, size)
        for mats, moves in plan:
            y = x.reshape(*shape, size, size)
            for ax, trans in moves:  # Y^{a'} = Σ_a T(a, a') X^a along link ax
                y = np.moveaxis(np.tensordot(trans, y, axes=([0], [ax])), 0, ax)
            y = y.reshape(modes, size, size)
            x = mats @ y @ mats.transpose(0, 2, 1)
        return x.reshape(-1)

    n = modes * size * size
    return LinearOperator((n, n), matvec=apply, dtype=np.float64)


def component_radius(ags: AgeSystem, comp: Component, loss: npt.ArrayLike) -> float:
    """ρ₂ of one component (per hyperperiod)."""
    op = component_map(ags, comp, loss)
    n = op.shape[0]
    if n < DENSE_BELOW:
        dense = np.column_stack([op.matvec(e) for e in np.eye(n)])
        return float(np.max(np.abs(np.linalg.eigvals(dense))))
    size = comp.index.size
    start = np.broadcast_to(np.eye(size), (comp.modes, size, size)).reshape(-1) / comp.modes
    return operator_radius(op, start)


def radius(ags: AgeSystem, loss: npt.ArrayLike) -> float:
    """ρ₂ of the whole followers' block at ``loss`` (per link): the largest over its
    components (``ags`` built for at least the links that lose here)."""
    return max((component_radius(ags, c, loss) for c in ags.components), default=0.0)


def age_loss_margin(model: AgeModel) -> float:
    """The largest uniform Bernoulli q with ρ₂ < 1 (1: every one scanned up to
    LOSS_TOP), a scan then bisection as :func:`~platoonlab.analysis.mean_square.loss_margin`."""
    nl = len(model.spec.links)
    ags = age_system(model, np.ones(nl))
    free = age_system(model, np.zeros(nl))

    def ok(q: float) -> bool:
        return radius(ags if q > 0 else free, np.full(nl, q)) <= 1.0 - STABLE_TOL

    return scan_margin(ok)
