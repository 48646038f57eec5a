"""A jitter distribution from outside platoonlab: an extra delay of 0 or ``extra`` [s],
each with probability 1/2 (a retransmission that doubles a packet's airtime)."""

from __future__ import annotations

from typing import Any, Literal

import numba
import numpy as np

from platoonlab.comms import jitter_model, rng
from platoonlab.config import Delay, JitterSection


class TwoPointJitter(JitterSection):
    dist: Literal["two-point"]
    extra: Delay


@jitter_model("two-point", TwoPointJitter, span=lambda par: par[0])
@numba.njit(cache=True)
def two_point(params: Any, seed: np.uint64, link: int, counter: int) -> float:
    u = rng.uniform(seed, rng.JITTER * rng.STREAM_STRIDE + link, counter)
    return params[0] if u < 0.5 else 0.0
