"""Every string criterion of a homogeneous MPF platoon, exact, for many parameter sets at once.

On MPF the followers' loop matrix M(s) is lower triangular (a vehicle listens only to those
ahead), so the whole platoon is internally stable iff each distinct scalar loop
``tau s^3 + s^2 + r_i e^{-Δs}(ka s^2 + (kv + kp h) s + kp)``, r_i = min(r, i), is
(:func:`platoonlab.analysis.margins.loop_stability`, closed form), and its positions follow
the recursion (eq. ``transfer_function_H`` with each vehicle's own r_i)::

    P_0 = 1,   P_i = Σ_{l=1..r_i} H_l^{(r_i)} P_{i-l},   E_i = P_{i-1} - P_i - h s P_i,

which equals the general interconnection (:mod:`platoonlab.analysis.interconnection`) on
these platoons. The ratio norms ``||P_i/P_{i-1}||∞``, ``||E_i/E_{i-1}||∞`` and the paper's
``r_i ||H_l^{(r_i)}||∞`` are evaluated, vectorised over every parameter set:

- ``exact=False``: on a coarse log grid (and the ω -> ∞ limit on a few delay phases). Each
  value is a lower bound of the true norm, so a margin is an upper bound: a set it rejects
  is truly rejected (the screen of :mod:`platoonlab.analysis.design`);
- ``exact=True``: the dense grid with golden-section refinement of the peaks
  (:func:`platoonlab.analysis.peaks.hinf`) and the ω -> ∞ limit on 720 phases, as
  :func:`platoonlab.analysis.interconnection.string_norms` does.

A platoon of N vehicles is a prefix of any longer one (nobody listens backwards), so the
verdicts for N cover every size 2..N at once.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from platoonlab.analysis.frequency import hinf_h_l, magnitude_h_l
from platoonlab.analysis.interconnection import LIMIT_PHASES, OMEGA_LIMIT
from platoonlab.analysis.margins import loop_stability
from platoonlab.analysis.peaks import OMEGA_MAX, FloatArray, hinf, log_grid

__all__ = ["Batch", "BatchVerdicts", "FloatArray", "evaluate"]

ComplexArray = npt.NDArray[np.complex128]
BoolArray = npt.NDArray[np.bool_]

COARSE_GRID = log_grid(1e-3, 1e2, 30)  # screening frequencies [rad/s]
COARSE_PHASES = 48  # delay phases sampled for the ω -> ∞ limit when screening


@dataclass(frozen=True)
class Batch:
    """Parameter sets of one homogeneous MPF platoon (arrays broadcast to one shape ``S``)."""

    tau: FloatArray  # [s]
    kp: FloatArray  # [1/s^2]
    kv: FloatArray  # [1/s]
    ka: FloatArray  # [-]
    h: FloatArray  # [s]
    delay: FloatArray  # [s]
    n: int  # vehicles, leader included
    r: int  # predecessors (design r); r_i = min(r, i)
    delay_own_state: bool = True

    @staticmethod
    def of(
        *,
        tau: npt.ArrayLike,
        kp: npt.ArrayLike,
        kv: npt.ArrayLike,
        ka: npt.ArrayLike,
        h: npt.ArrayLike,
        delay: npt.ArrayLike,
        n: int,
        r: int,
        delay_own_state: bool = True,
    ) -> Batch:
        a = [
            np.ascontiguousarray(x, dtype=np.float64)
            for x in np.broadcast_arrays(
                *(np.asarray(v, np.float64) for v in (tau, kp, kv, ka, h, delay))
            )
        ]
        return Batch(a[0], a[1], a[2], a[3], a[4], a[5], n, r, delay_own_state)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.tau.shape

    @property
    def r_values(self) -> tuple[int, ...]:
        return tuple(range(1, min(self.r, self.n - 1) + 1))


def _responses(b: Batch, w: FloatArray, z: ComplexArray | None) -> tuple[ComplexArray, ...]:
    """``(P_1..P_{N-1}, E_1..E_{N-1})`` over P_0 at ``w`` (shape ``S + (K,)``), each ``S+(K,)``.

    ``z`` overrides the delay factor ``e^{-jωΔ}`` (the ω -> ∞ limit samples it).
    """
    tau, kp, kv, ka, h, dl = (a[..., None] for a in (b.tau, b.kp, b.kv, b.ka, b.h, b.delay))
    s = 1j * w
    s2 = s * s
    e = np.exp(-s * dl) if z is None else z
    own = e if b.delay_own_state else 1.0
    base = ka * s2 + kv * s + kp  # numerator of H_r (l = r), eq. transfer_function_H
    kphs = kp * h * s
    q = base + kphs
    lag = (tau * s + 1.0) * s2
    pos: list[ComplexArray] = [np.ones(np.broadcast_shapes(s.shape, tau.shape), np.complex128)]
    for i in range(1, b.n):
        ri = min(b.r, i)
        acc = base * pos[i - ri]
        for l in range(1, ri):  # noqa: E741 - the paper's index l
            acc = acc + (base - (ri - l) * kphs) * pos[i - l]
        pos.append(e * acc / (lag + ri * own * q))
    hs = h * s
    errs = [pos[i - 1] - (1.0 + hs) * pos[i] for i in range(1, b.n)]
    return (*pos[1:], *errs)


def _ratios(
    b: Batch, w: FloatArray, z: ComplexArray | None = None
) -> tuple[FloatArray, FloatArray]:
    """``|P_i/P_{i-1}|`` (i = 1..N-1) then ``|E_i/E_{i-1}|`` (i = 2..N-1), ``S+(K, 2N-3)``;
    and ``|P_{N-1}/P_0|``, ``S+(K,)``."""
    out = _responses(b, w, z)
    m = b.n - 1
    one = np.ones_like(out[0])
    pos, err = (one, *out[:m]), out[m:]
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        cols = [np.abs(pos[i] / pos[i - 1]) for i in range(1, m + 1)]
        cols += [np.abs(err[i] / err[i - 1]) for i in range(1, m)]
        mags = np.stack(np.broadcast_arrays(*cols), axis=-1)
    res: FloatArray = np.where(np.isnan(mags), np.inf, mags)
    last: FloatArray = np.abs(out[m - 1])
    return res, last


@dataclass(frozen=True)
class BatchVerdicts:
    """Exact (or screening) verdicts for every set of a :class:`Batch` (arrays ``S + ...``)."""

    internally_stable: BoolArray  # S
    delay_margin: FloatArray  # S [s]
    position: FloatArray  # S + (N-1,): ||P_i/P_{i-1}||∞, i = 1..N-1
    spacing: FloatArray  # S + (N-2,): ||E_i/E_{i-1}||∞, i = 2..N-1
    paper: FloatArray  # S + (N-1,): r_i max_l ||H_l^{(r_i)}||∞ (<= 1 meets the spec)
    leader_to_last: FloatArray  # S: ||P_{N-1}/P_0||∞

    def margins(self) -> dict[str, FloatArray]:
        """Relative margins ``1 - norm/bound`` per criterion; -inf where unstable."""
        m = {
            "error": 1.0 - _max(self.spacing),
            "position": 1.0 - _max(self.position),
            "paper": 1.0 - _max(self.paper),
        }
        m["all"] = np.minimum(np.minimum(m["error"], m["position"]), m["paper"])
        return {k: np.where(self.internally_stable, v, -np.inf) for k, v in m.items()}


def _max(a: FloatArray) -> FloatArray:
    out: FloatArray = a.max(axis=-1) if a.shape[-1] else np.full(a.shape[:-1], -np.inf)
    return out


def evaluate(b: Batch, *, exact: bool) -> BatchVerdicts:
    """Internal stability, delay margin and every ratio norm of each set of ``b``."""
    shape = b.shape
    stable = np.ones(shape, dtype=bool)
    dmargin = np.full(shape, np.inf)
    paper_r: dict[int, FloatArray] = {}
    common = {"tau": b.tau, "kp": b.kp, "kv": b.kv, "ka": b.ka, "h": b.h, "delay": b.delay}
    for r in b.r_values:
        loop = loop_stability(**common, r=r, delay_own_state=b.delay_own_state)
        stable &= loop.stable
        dmargin = np.minimum(dmargin, loop.delay_margin)
        worst = np.zeros(shape)
        for l in range(1, r + 1):  # noqa: E741
            if exact:
                norm = hinf_h_l(**common, r=r, l=l, delay_own_state=b.delay_own_state).norm
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    mag = magnitude_h_l(
                        COARSE_GRID,
                        **{k: v[..., None] for k, v in common.items()},
                        r=np.full(1, float(r)),
                        l=np.full(1, float(l)),
                        delay_own_state=b.delay_own_state,
                    )
                norm = np.nan_to_num(mag, nan=np.inf).max(axis=-1)
            worst = np.maximum(worst, norm)
        paper_r[r] = r * worst
    paper = np.stack([paper_r[min(b.r, i)] for i in range(1, b.n)], axis=-1)
    ratios, last = _norms(b, exact)
    m = b.n - 1
    return BatchVerdicts(
        internally_stable=stable,
        delay_margin=dmargin,
        position=ratios[..., :m],
        spacing=ratios[..., m:],
        paper=paper,
        leader_to_last=last,
    )


def _limit(b: Batch, phases: int) -> FloatArray:
    """The ω -> ∞ limit of every ratio: sup over the delay factor on the unit circle."""
    theta = np.linspace(0.0, 2 * np.pi, phases, endpoint=False)
    w = np.full(phases, OMEGA_LIMIT)
    out: FloatArray = _ratios(b, w, np.exp(-1j * theta))[0].max(axis=-2)
    return out


def _top(b: Batch) -> float:
    """Grid top [rad/s]: ten times the largest corner ``(1 + r ka)/tau``, at least 1e3."""
    corner = float(np.max((1.0 + b.r * b.ka) / b.tau)) if b.tau.size else 1.0
    return max(OMEGA_MAX, 10.0 * corner)


def _norms(b: Batch, exact: bool) -> tuple[FloatArray, FloatArray]:
    """Sup over ω of every ratio column of :func:`_ratios` (``S + (2N-3,)``) and of
    ``|P_{N-1}/P_0|`` (``S``)."""
    cols = 2 * b.n - 3
    if not exact:
        grid = np.concatenate([COARSE_GRID, [_top(b)]])
        mags, last = _ratios(b, grid)
        coarse: FloatArray = np.maximum(mags.max(axis=-2), _limit(b, COARSE_PHASES))
        return coarse, np.maximum(last.max(axis=-1), 1.0)
    grid = log_grid(hi=_top(b))

    def magnitude(w: FloatArray) -> FloatArray:
        # w: S + (cols + 1, K). On the shared grid (zero strides) one pass serves every
        # column; in the golden refinement each column has its own ω: evaluate all, keep
        # the diagonal. Column ``cols`` is |P_{N-1}/P_0|.
        if w.ndim >= 2 and w.strides[-2] == 0:
            vals, last = _ratios(b, w[..., 0, :])  # S + (K, cols), S + (K,)
            both = np.concatenate([vals, last[..., None]], axis=-1)
            out: FloatArray = np.moveaxis(both, -1, -2)
            return out
        vals, last = _ratios(_expand(b, 1), w)  # S + (cols+1, K, cols), S + (cols+1, K)
        both = np.concatenate([vals, last[..., None]], axis=-1)
        diag: FloatArray = np.diagonal(both, axis1=-3, axis2=-1)  # S + (K, cols + 1)
        return np.moveaxis(diag, -1, -2)

    at_zero = np.zeros((*b.shape, cols + 1))
    at_zero[..., cols] = 1.0  # |P_{N-1}(0)/P_0(0)| = 1
    peak = hinf(magnitude, (*b.shape, cols + 1), grid=grid, at_zero=at_zero)
    norm: FloatArray = np.maximum(peak.norm[..., :cols], _limit(b, LIMIT_PHASES))
    return norm, peak.norm[..., cols]


def _expand(b: Batch, k: int) -> Batch:
    """``b`` with ``k`` trailing unit axes, to broadcast against per-column frequencies."""
    idx = (..., *([None] * k))
    return Batch(
        b.tau[idx], b.kp[idx], b.kv[idx], b.ka[idx], b.h[idx], b.delay[idx], b.n, b.r,
        b.delay_own_state,
    )  # fmt: skip
