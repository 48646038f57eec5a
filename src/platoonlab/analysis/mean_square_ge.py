"""Mean-square stability under Gilbert–Elliott loss: a Markov (not i.i.d.) jump system.

Each link l with Gilbert–Elliott loss (:mod:`platoonlab.comms.gilbert_elliott`) carries a
two-state chain ``s_l`` (0 good, 1 bad): the packet due at a step is lost with
``loss_good`` or ``loss_bad`` by the current state, then the state moves (good→bad with
``p_gb``, bad→good with ``p_bg``), with independent draws; a link's chain moves only at its
packets (per dt step on a continuous link, as the kernel draws). The mode of the jump
system is the joint state ``s = (s_l)`` of the Gilbert–Elliott links (2^M modes); links
with Bernoulli loss stay i.i.d. factors. With the mode-conditioned second moments
``X_k^s = E[x_k x_k^T 1{s_k = s}]`` (Costa, Fragoso and Marques, "Discrete-Time Markov Jump
Linear Systems", Springer 2005, ch. 3, Markov case, eq. 3.8 and Proposition 3.6), one base
step k of :mod:`~platoonlab.analysis.mean_square`'s jump system is::

    Y^s     = Ā_k(s) X^s Ā_k(s)^T + Σ_{l due} v_l(s) D_{k,l} X^s D_{k,l}^T
    X^{s'}  = Σ_s Π_{l due} P_l(s_l, s'_l) Π_{l not due} 1{s_l = s'_l} Y^s

with ``Ā_k(s) = A_k(0) + Σ_l (1 - p_l(s)) D_{k,l}``, ``v_l(s) = p_l(s) (1 - p_l(s))`` and
``p_l(s)`` the loss probability of link l in mode s (the loss draw and the move are
independent given the mode, and the loss of step k is independent of x_k given it). The
loop is mean-square stable iff the spectral radius of that operator over one hyperperiod
is below 1 (ibid., Theorem 3.9); it is positive on the cone of tuples of PSD matrices, so
the dominant eigenvalue (ARPACK) is its radius.

Cut-off: the operator has 2^M n_f² unknowns, M the links with Gilbert–Elliott loss; at most
:data:`MAX_GE_LINKS` links (64 modes, about 2·10^5 unknowns on the paper's platform, a few
seconds per evaluation) are analysed, more is refused with that reason.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.sparse.linalg import LinearOperator

from platoonlab.analysis.mean_square import JumpSystem, operator_radius
from platoonlab.errors import AnalysisError

F = npt.NDArray[np.float64]

MAX_GE_LINKS = 6
"""Most links with Gilbert–Elliott loss analysed: the joint chain has 2^M modes [-]."""


@dataclass(frozen=True)
class GELink:
    """The chain of one link: ``(p_gb, p_bg, loss_good, loss_bad)``."""

    p_gb: float
    p_bg: float
    loss_good: float
    loss_bad: float

    @property
    def transition(self) -> F:
        """``P[s, s']``, s = 0 good, 1 bad."""
        return np.array([[1.0 - self.p_gb, self.p_gb], [self.p_bg, 1.0 - self.p_bg]])

    @property
    def stationary_loss(self) -> float:
        """``(p_bg loss_good + p_gb loss_bad) / (p_gb + p_bg)`` (the good state's loss if
        the chain never moves)."""
        total = self.p_gb + self.p_bg
        if total == 0.0:
            return self.loss_good
        return (self.p_bg * self.loss_good + self.p_gb * self.loss_bad) / total


def markov_moment_map(
    js: JumpSystem, bernoulli: npt.ArrayLike, chains: dict[int, GELink]
) -> LinearOperator:
    """The operator ``(X^s)_s -> (X^s)_s`` over one hyperperiod; ``bernoulli[l]`` is the
    i.i.d. loss of the links not in ``chains`` (link index -> its chain)."""
    if len(chains) > MAX_GE_LINKS:
        raise AnalysisError(
            f"Gilbert-Elliott loss on {len(chains)} links: the joint chain has"
            f" 2^{len(chains)} modes, more than the {2**MAX_GE_LINKS} (2^{MAX_GE_LINKS}) analysed"
        )
    q = np.asarray(bernoulli, dtype=np.float64)
    order = sorted(chains)
    axis = {m: k for k, m in enumerate(order)}
    mm = len(order)
    modes = 1 << mm
    bits = np.array([[(s >> (mm - 1 - k)) & 1 for k in range(mm)] for s in range(modes)])
    nf = js.size
    plan = []
    for st in js.steps:
        abar = np.broadcast_to(st.a0, (modes, nf, nf)).copy()
        terms: list[tuple[F, Any]] = []
        moves = []
        for m, d in zip(st.links, st.d, strict=True):
            if m in chains:
                ch = chains[m]
                p = np.where(bits[:, axis[m]] == 1, ch.loss_bad, ch.loss_good)
                moves.append((axis[m], ch.transition))
            else:
                p = np.full(modes, q[m])
            abar += (1.0 - p)[:, None, None] * d[None]
            var = p * (1.0 - p)
            if np.any(var > 0.0):
                terms.append((var, d))
        plan.append((abar, terms, moves))
    shape = (2,) * mm + (nf, nf)

    def apply(vec: npt.NDArray[Any]) -> npt.NDArray[Any]:
        x = np.asarray(vec).reshape(modes, nf, nf)
        for abar, terms, moves in plan:
            y = abar @ x @ abar.transpose(0, 2, 1)
            for var, d in terms:
                y = y + var[:, None, None] * (d @ x @ d.T)
            t = y.reshape(shape)
            for ax, trans in moves:  # X^{s'} = Σ_{s_l} P(s_l, s'_l) Y^s along link l's axis
                t = np.moveaxis(np.tensordot(trans, t, axes=([0], [ax])), 0, ax)
            x = t.reshape(modes, nf, nf)
        return x.reshape(-1)

    return LinearOperator((modes * nf * nf, modes * nf * nf), matvec=apply, dtype=np.float64)


def markov_radius(js: JumpSystem, bernoulli: npt.ArrayLike, chains: dict[int, GELink]) -> float:
    """ρ₂ of :func:`markov_moment_map` (per hyperperiod)."""
    op = markov_moment_map(js, bernoulli, chains)
    nf, size = js.size, op.shape[0]
    modes = size // (nf * nf)
    start = np.broadcast_to(np.eye(nf), (modes, nf, nf)).reshape(-1) / modes
    return operator_radius(op, start)


def p_gb_margin(js: JumpSystem, bernoulli: npt.ArrayLike, chains: dict[int, GELink]) -> float:
    """The largest good-to-bad probability ``p_gb`` (the same on every Gilbert–Elliott
    link, each keeping its ``p_bg`` and state losses) with ρ₂ < 1: a scan of
    :data:`~platoonlab.analysis.mean_square.LOSS_SCAN` points of [0, 1], then bisection
    to :data:`~platoonlab.analysis.mean_square.LOSS_TOL` (1: every scanned ``p_gb``
    holds; 0: unstable with ``p_gb = 0``, where a link stays in its first state)."""
    from dataclasses import replace

    from platoonlab.analysis.mean_square import STABLE_TOL, scan_margin

    def ok(x: float) -> bool:
        moved = {m: replace(ch, p_gb=x) for m, ch in chains.items()}
        return markov_radius(js, bernoulli, moved) <= 1.0 - STABLE_TOL

    return scan_margin(ok, top=1.0)
