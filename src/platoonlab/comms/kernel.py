"""The channel inside the compiled engine: packet loss and delay, delayed samples, staleness.

All functions are Numba kernels on one link of one run. Loss and jitter are the registered
models' draws (:mod:`platoonlab.comms.models`); random draws come from
:mod:`platoonlab.comms.rng` keyed by the run's seed, the link and the packet (or step).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab.comms import models, rng
from platoonlab.jit import njit

# Column indices of a link row (see platoonlab.comms.channel.COLUMNS).
DELAY, BEACON, PERIOD, JKIND = range(4)
J0 = 4  # the jitter's parameter vector
LMODEL = J0 + models.JITTER_WIDTH
L0 = LMODEL + 1  # the loss model's parameter vector
LOSS = L0  # Bernoulli's p
JW, LW = models.JITTER_WIDTH, models.LOSS_WIDTH


@njit(cache=True, inline="always")
def packet_lost(
    draws: Any, row: Any, lstate: Any, link: int, seed: np.uint64, counter: int, distance: float
) -> bool:
    """Is packet ``counter`` of ``link`` (parameter row ``row``) lost, sent over
    ``distance`` [m]? Bernoulli inline (the common case), every other model through its
    registered draw in ``draws`` (:func:`platoonlab.comms.models.loss_draws`), which may
    move the link's state ``lstate[link]``."""
    code = int(row[LMODEL])
    if code == 0:
        return bernoulli_loss(row[LOSS], link, seed, counter)
    return bool(draws[code](row[L0 : L0 + LW], lstate[link], seed, link, counter, distance))


@njit(cache=True, inline="always")
def packet_delay(draws: Any, row: Any, link: int, seed: np.uint64, counter: int) -> float:
    """Total delay of packet ``counter`` [s]: Δ plus the extra its jitter distribution
    (``draws``: :func:`platoonlab.comms.models.jitter_draws`) draws, kept >= 0."""
    kind = int(row[JKIND])
    if kind == 0:
        return float(row[DELAY])
    return float(max(0.0, row[DELAY] + draws[kind - 1](row[J0 : J0 + JW], seed, link, counter)))


@njit(cache=True, inline="always")
def bernoulli_loss(p_loss: float, link: int, seed: np.uint64, counter: int) -> bool:
    """Bernoulli loss of packet ``counter`` of ``link`` (no array: the hot path; the same
    draw as :func:`platoonlab.comms.bernoulli.bernoulli`)."""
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
