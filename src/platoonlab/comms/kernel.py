"""The channel models inside the compiled engine: loss, jitter, delayed samples, staleness.

All functions are Numba kernels on one link of one run; random draws come from
:mod:`platoonlab.comms.rng` keyed by the run's seed, the link and the packet (or step).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoonlab.comms import rng
from platoonlab.jit import njit

# Column indices of a link row (see platoonlab.comms.channel.COLUMNS).
DELAY, BEACON, PERIOD, JKIND, JPAR, LMODEL, LOSS, P_GB, P_BG, L_GOOD, L_BAD = range(11)


@njit(cache=True)
def draw_loss(row: Any, bad: Any, link: int, seed: np.uint64, counter: int) -> bool:
    """Is packet ``counter`` of ``link`` lost? Updates the Gilbert–Elliott state ``bad[link]``.

    Gilbert–Elliott (Gilbert 1960, Elliott 1963): the packet is lost with ``loss_bad`` or
    ``loss_good`` according to the current state, then the state moves good→bad with
    ``p_gb`` or bad→good with ``p_bg``.
    """
    return loss_at(
        row[LMODEL],
        row[LOSS],
        row[P_GB],
        row[P_BG],
        row[L_GOOD],
        row[L_BAD],
        bad,
        link,
        seed,
        counter,
    )


@njit(cache=True)
def loss_at(
    model: float,
    p_loss: float,
    p_gb: float,
    p_bg: float,
    loss_good: float,
    loss_bad: float,
    bad: Any,
    link: int,
    seed: np.uint64,
    counter: int,
) -> bool:
    """:func:`draw_loss` on the row's values as scalars."""
    if model == 0.0:
        return bernoulli_loss(p_loss, link, seed, counter)
    stream = rng.LOSS * rng.STREAM_STRIDE + link
    p = loss_bad if bad[link] else loss_good
    lost = rng.uniform(seed, stream, counter) < p
    w = rng.uniform(seed, rng.LOSS_STATE * rng.STREAM_STRIDE + link, counter)
    if bad[link]:
        if w < p_bg:
            bad[link] = False
    elif w < p_gb:
        bad[link] = True
    return bool(lost)


@njit(cache=True, inline="always")
def bernoulli_loss(p_loss: float, link: int, seed: np.uint64, counter: int) -> bool:
    """Bernoulli loss of packet ``counter`` of ``link`` (no array: the hot path)."""
    if p_loss <= 0.0:
        return False
    return bool(rng.uniform(seed, rng.LOSS * rng.STREAM_STRIDE + link, counter) < p_loss)


@njit(cache=True, inline="always")
def loss_key(seed: np.uint64, link: int) -> np.uint64:
    """The key of the loss stream of ``link`` in the run of ``seed``, for
    :func:`bernoulli_loss_keyed`: the part of :func:`platoonlab.comms.rng.uniform` that
    depends only on the seed and the stream, computed once per run and link."""
    return rng.stream_key(seed, rng.LOSS * rng.STREAM_STRIDE + link)


@njit(cache=True, inline="always")
def bernoulli_loss_keyed(p_loss: float, key: np.uint64, counter: int) -> bool:
    """:func:`bernoulli_loss` with the stream keyed by :func:`loss_key` (the same draw, one
    mixing round per packet instead of two)."""
    if p_loss <= 0.0:
        return False
    return bool(rng.uniform_keyed(key, counter) < p_loss)


@njit(cache=True)
def draw_delay(row: Any, link: int, seed: np.uint64, counter: int) -> float:
    """Total delay of packet ``counter`` [s]: Δ plus its jitter, kept >= 0."""
    kind = row[JKIND]
    if kind == 0.0:
        return float(row[DELAY])
    stream = rng.JITTER * rng.STREAM_STRIDE + link
    if kind == 1.0:
        extra = row[JPAR] * rng.uniform(seed, stream, counter)
    elif kind == 2.0:
        extra = row[JPAR] * rng.normal(seed, stream, counter)
    else:
        extra = -row[JPAR] * math.log(1.0 - rng.uniform(seed, stream, counter))
    return float(max(0.0, row[DELAY] + extra))


@njit(cache=True)
def delayed_sample(
    hist: Any, j: int, k: int, q: int, c: Any, t_sample: float, p0: float, v0: float, out: Any
) -> None:
    """State (p, v, a, u) of vehicle ``j`` at ``t_sample = t_k - Δ`` into ``out``.

    ``Δ = q dt - s``: the stored sample of step ``k - q`` is advanced by ``s`` with the
    exact lag coefficients ``c`` and the command held over that step. Before the start the
    vehicle is taken to have driven at its initial speed ``v0`` (at rest by default).
    """
    if k - q < 0:
        out[0] = p0 + v0 * t_sample
        out[1] = v0
        out[2] = 0.0
        out[3] = 0.0
        return
    slot = (k - q) % hist.shape[0]
    p = hist[slot, j, 0]
    v = hist[slot, j, 1]
    a = hist[slot, j, 2]
    u = hist[slot, j, 3]
    out[0] = p + c[4] * v + c[5] * a + c[6] * u
    out[1] = v + c[2] * a + c[3] * u
    out[2] = c[0] * a + c[1] * u
    out[3] = u


@njit(cache=True)
def predict(state: Any, age: float, out: Any) -> None:
    """Extrapolate a received (p, v, a, u) over its ``age`` [s] with its acceleration."""
    out[0] = state[0] + state[1] * age + 0.5 * state[2] * age * age
    out[1] = state[1] + state[2] * age
    out[2] = state[2]
    out[3] = state[3]
