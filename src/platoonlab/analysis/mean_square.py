"""Mean-square stability of the sampled loop under Bernoulli packet loss with hold.

The kernel draws every packet's loss independently (Bernoulli with probability ``q_l``
per packet on link l, :mod:`platoonlab.comms.kernel`); a lost packet leaves the receiver
holding its previous copy (``comms.stale = "hold"``). On the lifted grid of
:mod:`~platoonlab.analysis.sampled_model` a loss drops the update of that link's held copy
at its arrival step, so the followers' block is a Markov jump linear system with i.i.d.
modes ``σ_k = (σ_{k,l})``, ``σ_{k,l} = 1`` when the packet due at step k on link l arrives::

    x_{k+1} = A_k(σ_k) x_k,      A_k(σ) = A_k(0) + Σ_l σ_l D_{k,l}

``A_k`` is affine in each ``σ_l`` (a held copy is ``σ new + (1 - σ) old`` and the law is
linear in the copies) with no products between links, so with ``σ̄_l = 1 - q_l`` and
independent links the second moment ``X_k = E[x_k x_k^T]`` obeys (Costa, Fragoso and
Marques, "Discrete-Time Markov Jump Linear Systems", Springer 2005, ch. 3, for i.i.d. modes)::

    X_{k+1} = Ā_k X_k Ā_k^T + Σ_l q_l (1 - q_l) D_{k,l} X_k D_{k,l}^T,   Ā_k = A_k(σ̄)

The loop is mean-square stable iff the spectral radius ρ₂ of that operator composed over
one hyperperiod is below 1 (ibid., Theorem 3.9). The operator maps the cone of positive
semidefinite matrices into itself, so ρ₂ is its dominant eigenvalue (Krein-Rutman), found
with ARPACK on the matrix-to-matrix map. Without loss ρ₂ = ρ² (ρ: the sampled block's
radius). A held copy that is never refreshed keeps its value: ρ₂ >= max q_l on beacon
links, so ρ₂ -> 1 as q -> 1 whatever the topology.

Structure (issue 16): with predecessors only (PF, MPF, TPF, PLF with the leader ahead) the
followers' block is block-triangular in the vehicle order for every σ, and so is the
second-moment operator: its spectrum is that of the diagonal blocks, each vehicle's own
loop, which loss does not reach: ρ₂ = max(ρ², q) and loss cannot destabilise it in mean
square. A bidirectional topology (BD, BDL) couples the vehicles through the held copies,
and loss can.

``loss_margin`` is the largest uniform loss probability q (on every link) with ρ₂ < 1:
a scan, then bisection to :data:`LOSS_TOL`; 1 when every q < 1 is stable.

Mean-square string gains: :mod:`~platoonlab.analysis.mean_square_gain` (the ratios of the
time-averaged second moments under a sinusoidal leader, peaked below π/T_H), next to the
same gains without loss; ``ms_string_stable`` is mean-square stability and every spacing
gain ``E_i/E_{i-1}`` (i >= 2) <= 1, the ``error`` criterion of ``analyze``.
Gilbert-Elliott loss: :mod:`~platoonlab.analysis.mean_square_ge` (Markov modes; stability
and ``ge_p_gb_margin``, the largest good-to-bad probability with it; no gains).

The timeout fallback and prediction of stale data make the law depend on each link's age:
:mod:`~platoonlab.analysis.mean_square_age` (stability and the loss margin; no gains).
The largest loss with mean-square string stability: :mod:`~platoonlab.analysis.mean_square_string`.

Left out: other loss models (distance: its probability moves with the gap); named in the
reason when the config has it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.sparse.linalg import LinearOperator, eigs

from platoonlab.analysis.sampled_model import (
    Layout,
    SampledSpec,
    Timing,
    arrivals,
    history_needed,
    spec_of,
    step_matrices,
    timing,
)
from platoonlab.comms import channel, models
from platoonlab.config import Config
from platoonlab.errors import AnalysisError

if TYPE_CHECKING:
    from platoonlab.analysis.mean_square_string import StringLossMargin

F = npt.NDArray[np.float64]

STABLE_TOL = 1e-9  # ρ₂ <= 1 - STABLE_TOL counts as stable [-]
LOSS_TOL = 1e-3  # bisection tolerance of the loss margin [-]
LOSS_SCAN = 20  # grid points of the loss scan on [0, 1) [-]
LOSS_TOP = 0.999  # the largest loss probability the scan tries [-]
NCV = 40  # Arnoldi vectors of the eigenvalue search [-]
EIG_K = 6  # eigenvalues sought: ρ² e^{±2jφ} share the modulus of ρ² = |λ|², so k = 1 stalls
EIG_TOL = 1e-9  # relative tolerance of ρ₂ [-]
GAIN_TOL = 1e-9  # relative slack of a mean-square gain against 1, as the sampled ratios [-]
GE_MODEL = "gilbert-elliott"


@dataclass(frozen=True)
class JumpStep:
    """One base step of the jump system on the followers' block: ``A(0)`` and the
    per-link increments ``D_l`` of the links whose packet is due at that step."""

    a0: F  # (nf, nf)
    links: tuple[int, ...]
    d: tuple[F, ...]  # (nf, nf) each


@dataclass(frozen=True)
class JumpSystem:
    """The followers' block of the lifted loop as a jump system over one hyperperiod."""

    spec: SampledSpec
    timing: Timing
    steps: tuple[JumpStep, ...]

    @property
    def size(self) -> int:
        return int(self.steps[0].a0.shape[0])


def jump_system(spec: SampledSpec) -> JumpSystem:
    """Build :class:`JumpSystem` of ``spec`` on the followers' grid (continuous lossy
    links force the dt grid: their loss is drawn at every dt step)."""
    t = timing(spec, fine_links=True, followers=True)
    lay = Layout(n=spec.n, links=len(spec.links), hist=history_needed(spec, t))
    fol = lay.follower_block()
    ix = np.ix_(fol, fol)
    none = np.zeros(len(spec.links), dtype=np.bool_)
    out = []
    for phase in range(t.steps):
        a0 = step_matrices(spec, t, lay, phase, received=none)[0][ix]
        due = arrivals(spec, t, phase)
        links, ds = [], []
        for m in np.flatnonzero(due):
            only = none.copy()
            only[m] = True
            d = step_matrices(spec, t, lay, phase, received=only)[0][ix] - a0
            links.append(int(m))
            ds.append(d)
        out.append(JumpStep(a0=a0, links=tuple(links), d=tuple(ds)))
    return JumpSystem(spec=spec, timing=t, steps=tuple(out))


def second_moment_map(js: JumpSystem, loss: npt.ArrayLike) -> LinearOperator:
    """``vec X_0 -> vec X_L``: the second-moment operator over one hyperperiod with loss
    probability ``loss[l]`` per packet on link l."""
    q = np.asarray(loss, dtype=np.float64)
    nf = js.size
    steps = []
    for st in js.steps:
        abar = st.a0.copy()
        terms = []
        for m, d in zip(st.links, st.d, strict=True):
            abar += (1.0 - q[m]) * d
            var = q[m] * (1.0 - q[m])
            if var > 0.0:
                terms.append((var, d))
        steps.append((abar, terms))

    def apply(vec: npt.NDArray[Any]) -> npt.NDArray[Any]:
        x = np.asarray(vec).reshape(nf, nf)
        for abar, terms in steps:
            nxt = abar @ x @ abar.T
            for var, d in terms:
                nxt = nxt + var * (d @ x @ d.T)
            x = nxt
        return x.reshape(-1)

    return LinearOperator((nf * nf, nf * nf), matvec=apply, dtype=np.float64)


def operator_radius(op: LinearOperator, start: F) -> float:
    """The spectral radius of a second-moment operator ``op`` (ARPACK, the :data:`EIG_K`
    largest in magnitude), from ``start`` (a vector inside the cone of positive
    semidefinite moments, so the dominant mode is reached)."""
    size = op.shape[0]
    vals = eigs(
        op,
        k=min(EIG_K, size - 2),
        which="LM",
        v0=start,
        ncv=min(size - 1, NCV),
        return_eigenvectors=False,
        tol=EIG_TOL,
        maxiter=20_000,
    )
    return float(np.max(np.abs(vals)))


def second_moment_radius(js: JumpSystem, loss: npt.ArrayLike) -> float:
    """ρ₂: the spectral radius of :func:`second_moment_map` (per hyperperiod)."""
    return operator_radius(second_moment_map(js, loss), np.eye(js.size).reshape(-1))


def uniform(js: JumpSystem, q: float) -> F:
    """Loss ``q`` on every link."""
    return np.full(len(js.spec.links), q)


def scan_margin(ok: Callable[[float], bool], top: float = LOSS_TOP) -> float:
    """The largest x in [0, ``top``] up to which ``ok`` holds: ``ok`` on :data:`LOSS_SCAN`
    grid points, then bisection to :data:`LOSS_TOL` between the last that holds and the
    first that fails; 0 when ``ok(0)`` fails, 1 when every grid point holds. A failure
    only between two grid points that holds again at the next is not seen."""
    if not ok(0.0):
        return 0.0
    prev = 0.0
    for x in np.linspace(0.0, top, LOSS_SCAN + 1)[1:]:
        if not ok(float(x)):
            good, bad = prev, float(x)
            while bad - good > LOSS_TOL:
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if ok(mid) else (good, mid)
            return good
        prev = float(x)
    return 1.0


def loss_margin(js: JumpSystem) -> float:
    """The largest uniform loss probability with ρ₂ < 1 (1: every one up to LOSS_TOP)."""
    return scan_margin(lambda q: second_moment_radius(js, uniform(js, q)) <= 1.0 - STABLE_TOL)


def _finite(x: float) -> float | None:
    return x if np.isfinite(x) else None


@dataclass(frozen=True)
class MSGain:
    """One mean-square gain's sup over (0, π/T_H), where it is reached [rad/s], and the
    same gain without loss."""

    name: str
    norm: float
    omega: float
    loss_free: float
    loss_free_omega: float

    @property
    def holds(self) -> bool:
        return self.norm <= 1.0 + GAIN_TOL

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "norm": _finite(self.norm),
            "omega": _finite(self.omega),
            "holds": self.holds,
            "loss_free": {"norm": _finite(self.loss_free), "omega": _finite(self.loss_free_omega)},
        }


@dataclass(frozen=True)
class MSVehicle:
    """Follower ``index``: its mean-square position and spacing gains."""

    index: int
    position_gain: MSGain
    spacing_gain: MSGain | None  # i >= 2

    def to_dict(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "position_gain": self.position_gain.to_dict(),
            "spacing_gain": None if self.spacing_gain is None else self.spacing_gain.to_dict(),
        }


@dataclass(frozen=True)
class MeanSquare:
    """Mean-square verdicts of the sampled loop under its configured loss."""

    loss: tuple[float, ...]  # per link, in the kernel's link order (stationary loss for GE)
    second_moment_radius: float  # ρ₂ at the configured loss, per hyperperiod
    loss_free_radius: float  # ρ₂ without loss (= ρ²)
    loss_margin: float | None  # largest uniform Bernoulli q with ρ₂ < 1; None under GE
    notes: tuple[str, ...]
    model: str = "bernoulli"  # or "gilbert-elliott" (on some link)
    vehicles: tuple[MSVehicle, ...] | None = None  # None: gains not computed (GE)
    modes: int = 1  # modes of the jump system's Markov chain (1: i.i.d.)
    age_chain: bool = False  # timeout fallback / prediction: modes are the links' ages
    # largest uniform Bernoulli q with mean-square string stability (mean_square_string)
    string_margin: StringLossMargin | None = None
    # Gilbert-Elliott: the largest p_gb (every GE link, its p_bg kept) with ρ₂ < 1
    ge_margin: float | None = None

    @property
    def stable(self) -> bool:
        return self.second_moment_radius <= 1.0 - STABLE_TOL

    @property
    def string_stable(self) -> bool | None:
        """``ms_string_stable``: mean-square stable and every ``E_i/E_{i-1}`` gain <= 1
        (i >= 2); None where the gains are not computed."""
        if self.vehicles is None:
            return None
        return self.stable and all(
            v.spacing_gain.holds for v in self.vehicles if v.spacing_gain is not None
        )

    def to_dict(self) -> dict[str, Any]:
        return {
            "applies": True,
            "loss_model": self.model,
            "markov_modes": self.modes,
            "age_chain": self.age_chain,
            "mean_square_stable": self.stable,
            "second_moment_radius": self.second_moment_radius,
            "loss_free_radius": self.loss_free_radius,
            "loss": max(self.loss, default=0.0),
            "loss_per_link": list(self.loss),
            "loss_margin": self.loss_margin,
            "ge_p_gb_margin": self.ge_margin,
            "ms_string_stable": self.string_stable,
            "ms_string_loss_margin": None
            if self.string_margin is None
            else self.string_margin.overall,
            "ms_string_loss_margins": None
            if self.string_margin is None
            else self.string_margin.to_dict(),
            "ms_string_definition": "mean-square stable and sup over 0 < ω < π/T_H of"
            " sqrt(E|e_i|² / E|e_(i-1)|²) <= 1 for every i >= 2 (time-averaged second moments"
            " of the stationary response to a sinusoidal leader)",
            "vehicles": None if self.vehicles is None else [v.to_dict() for v in self.vehicles],
            "notes": list(self.notes),
        }


def _link_rows(config: Config) -> npt.NDArray[np.float64]:
    topo = config.topology
    links_ij = tuple((j, i) for i in range(topo.vehicles) for j in topo.neighbors[i])
    return channel.link_table(config.comms, links_ij, config.sim.dt)


def _reason(config: Config) -> str | None:
    rows = _link_rows(config)
    known = {0.0, float(models.loss(GE_MODEL).code)}
    if any(float(c) not in known for c in rows[:, channel.COL["loss_model"]]):
        return (
            "a loss model other than Bernoulli or Gilbert-Elliott: the jump system here has"
            " i.i.d. or Markov modes"
        )
    return None


def ge_chains(config: Config) -> dict[int, Any]:
    """Link index (kernel order) -> its Gilbert-Elliott chain, for the links that have one."""
    from platoonlab.analysis.mean_square_ge import GELink

    rows = _link_rows(config)
    code = float(models.loss(GE_MODEL).code)
    l0 = channel.COL["loss0"]
    return {
        m: GELink(*(float(x) for x in row[l0 : l0 + 4]))
        for m, row in enumerate(rows)
        if row[channel.COL["loss_model"]] == code
    }


def ms_vehicles(
    spec: SampledSpec, loss: npt.ArrayLike, loss_free: bool = True
) -> tuple[MSVehicle, ...]:
    """Every follower's mean-square gains at ``loss`` (per link) and, with ``loss_free``,
    without loss (else those are NaN)."""
    from platoonlab.analysis import mean_square_gain as msg
    from platoonlab.analysis.peaks import Peak

    fj = msg.forced_jump(spec)
    lossy = msg.gain_peaks(msg.adjoint(fj, loss))
    if loss_free:
        free = msg.gain_peaks(msg.adjoint(fj, np.zeros(len(spec.links))))
    else:
        nan = np.full_like(lossy.position.norm, np.nan)
        free = msg.GainPeaks(position=Peak(norm=nan, omega=nan),
                             spacing=Peak(norm=nan[1:], omega=nan[1:]))  # fmt: skip

    def gain(name: str, peak: Any, ref: Any, k: int) -> MSGain:
        return MSGain(
            name,
            float(peak.norm[k]),
            float(peak.omega[k]),
            float(ref.norm[k]),
            float(ref.omega[k]),
        )

    return tuple(
        MSVehicle(
            index=i,
            position_gain=gain(f"P{i}/P{i - 1}", lossy.position, free.position, i - 1),
            spacing_gain=None
            if i < 2
            else gain(f"E{i}/E{i - 1}", lossy.spacing, free.spacing, i - 2),
        )
        for i in range(1, spec.n)
    )


def unbounded_vehicles(n: int) -> tuple[MSVehicle, ...]:
    """Gains of a loop that is not mean-square stable: no stationary moments."""
    inf, nan = float("inf"), float("nan")
    return tuple(
        MSVehicle(
            index=i,
            position_gain=MSGain(f"P{i}/P{i - 1}", inf, nan, nan, nan),
            spacing_gain=None if i < 2 else MSGain(f"E{i}/E{i - 1}", inf, nan, nan, nan),
        )
        for i in range(1, n)
    )


def mean_square(config: Config, *, gains: bool = True, full: bool = True) -> MeanSquare:
    """The :class:`MeanSquare` verdicts of ``config`` (raises :class:`AnalysisError` when
    they do not apply); ``gains``: also the mean-square string gains (Bernoulli only);
    ``margin``: also the loss margin (a scan of ρ₂, most of the cost); a map point needs
    neither it (left None) nor the loss-free gains (``full=False``: both left out)."""
    from platoonlab.analysis.mean_square_ge import markov_radius

    reason = _reason(config)
    if reason is not None:
        raise AnalysisError(reason)
    spec = spec_of(config)
    js = jump_system(spec)
    chains = ge_chains(config)
    loss = tuple(
        chains[m].stationary_loss if m in chains else lk.loss for m, lk in enumerate(spec.links)
    )
    bern = tuple(0.0 if m in chains else lk.loss for m, lk in enumerate(spec.links))
    rho0 = second_moment_radius(js, uniform(js, 0.0))
    notes = []
    vehicles: tuple[MSVehicle, ...] | None = None
    string_margin: StringLossMargin | None = None
    ge_margin: float | None = None
    aged = config.comms.timeout is not None or (spec.predict and any(q > 0 for q in loss))
    if aged:
        from platoonlab.analysis import mean_square_age as msa

        if chains:
            raise AnalysisError(
                "Gilbert-Elliott loss with comms.timeout or prediction: the age chain is"
                " built for Bernoulli loss only"
            )
        model = msa.age_model(config)
        nl = len(spec.links)
        ags = msa.age_system(model, [q > 0 for q in loss])
        rho2 = msa.radius(ags, loss)
        rho0 = msa.radius(msa.age_system(model, np.zeros(nl)), np.zeros(nl))
        q_star = msa.age_loss_margin(model) if full else None
        biggest = max((c.modes for c in ags.components), default=1)
        notes.append(
            "Mean square: Bernoulli loss with each link's age in packets as a Markov chain"
            " (capped where it exceeds comms.timeout and the [fallback] law runs"
            + (", prediction over the age" if spec.predict else "")
            + f"), on {len(ags.components)} strongly connected block(s) of the sampled loop,"
            f" the largest with {biggest} age modes; exact for the linear loop (Costa,"
            " Fragoso and Marques 2005, ch. 3, Theorem 3.9)."
            + (" With prediction the mean-square gains are not computed." if spec.predict else "")
        )
    elif chains:
        from platoonlab.analysis.mean_square_ge import p_gb_margin

        rho2 = markov_radius(js, bern, chains)
        q_star = None
        ge_margin = p_gb_margin(js, bern, chains) if full else None
        notes.append(
            f"Mean square: Gilbert-Elliott loss on {len(chains)} link(s), a Markov jump linear"
            f" system with {2 ** len(chains)} modes on the sampled grid; exact for the linear"
            " loop (Costa, Fragoso and Marques 2005, ch. 3, Markov case, Theorem 3.9). The"
            " gains are not given here; the margin is in p_gb (ge_p_gb_margin). Monte-Carlo"
            " agrees on both sides (BD: rho_2 = 0.968 decays, 1.060 grows ×11.7 per 20 s"
            " against ×10.4 predicted); just above 1 the growth comes from rare long bursts"
            " that a finite batch of runs may not show."
        )
    else:
        rho2 = second_moment_radius(js, loss)
        q_star = loss_margin(js) if full else None
        notes.append(
            "Mean square: Bernoulli loss per packet with hold of the last one, as a Markov"
            " jump linear system on the sampled grid; exact for the linear loop (Costa,"
            " Fragoso and Marques 2005, Theorem 3.9)."
        )
    if gains and not chains and not (aged and spec.predict):
        # with a timeout: the gains of the loop without its fallback (CACC at every tick)
        q_bern = loss_margin(js) if aged and full else q_star
        stable = second_moment_radius(js, loss) <= 1.0 - STABLE_TOL
        vehicles = ms_vehicles(spec, loss, full) if stable else unbounded_vehicles(spec.n)
        if full and q_bern is not None:
            from platoonlab.analysis.mean_square_string import string_loss_margin

            string_margin = string_loss_margin(spec, js, q_bern)
            if string_margin is not None and string_margin.unsolved:
                notes.append(
                    "Mean-square string loss margin: a gain's fixed point did not converge"
                    " next to the mean-square boundary and counted as a failure, so the"
                    " margin is a lower bound."
                )
        notes.append(
            "Mean-square gains: sqrt of the ratio of time-averaged second moments under a"
            " sinusoidal leader, sup over 0 < ω < π/T_H; without loss they are the RMS"
            " ratios of the steady response (its harmonics included)."
            + (
                " With comms.timeout they (and ms_string_loss_margin) are the loop's without"
                " its fallback (CACC at every tick): the age chain gives stability only."
                if aged
                else ""
            )
        )
    if not any(q > 0 for q in loss):
        notes.append("No loss configured: ρ₂ is the loss-free ρ².")
    return MeanSquare(
        loss=loss,
        second_moment_radius=rho2,
        loss_free_radius=rho0,
        loss_margin=q_star,
        notes=tuple(notes),
        model=GE_MODEL if chains else "bernoulli",
        vehicles=vehicles,
        modes=(max((c.modes for c in ags.components), default=1) if aged else 1 << len(chains)),
        age_chain=aged,
        string_margin=string_margin,
        ge_margin=ge_margin,
    )


def mean_square_or_reason(config: Config) -> MeanSquare | str:
    """:func:`mean_square`, or the one-line reason it does not apply."""
    try:
        return mean_square(config)
    except AnalysisError as exc:
        return str(exc)
