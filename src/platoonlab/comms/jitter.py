"""Jitter distributions: the extra delay of each packet on top of Δ [s].

The packet's total delay is ``max(0, Δ + extra)``. Every draw is a pure function of the
run's seed, the link and the packet number (:mod:`platoonlab.comms.rng`). ``span`` is the
quantile that sizes the buffer of packets in flight: the maximum of the uniform, 6 std of
the normal (exceeded with probability 1e-9) and 10 means of the exponential (e^-10 =
4.5e-5; a packet beyond a full buffer is dropped, see
:func:`platoonlab.comms.channel.flight_capacity`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoonlab.comms import rng
from platoonlab.comms.models import jitter_model
from platoonlab.config.comms import ExponentialJitter, NormalJitter, UniformJitter
from platoonlab.jit import njit

_STREAM = rng.JITTER * rng.STREAM_STRIDE


@jitter_model("uniform", UniformJitter, span=lambda par: par[0])
@njit(cache=True)
def uniform(params: Any, seed: np.uint64, link: int, counter: int) -> float:
    """U(0, max), ``max = params[0]``."""
    return float(params[0] * rng.uniform(seed, _STREAM + link, counter))


@jitter_model("normal", NormalJitter, span=lambda par: 6.0 * par[0])
@njit(cache=True)
def normal(params: Any, seed: np.uint64, link: int, counter: int) -> float:
    """N(0, std^2), ``std = params[0]``."""
    return float(params[0] * rng.normal(seed, _STREAM + link, counter))


@jitter_model("exponential", ExponentialJitter, span=lambda par: 10.0 * par[0])
@njit(cache=True)
def exponential(params: Any, seed: np.uint64, link: int, counter: int) -> float:
    """Exponential with mean ``params[0]``."""
    return float(-params[0] * math.log(1.0 - rng.uniform(seed, _STREAM + link, counter)))
