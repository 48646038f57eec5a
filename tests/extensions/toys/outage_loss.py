"""A loss model from outside platoonlab: outages of a fixed length.

When no outage is under way, packet ``n`` starts one with probability ``start``; an outage
then loses exactly ``length`` consecutive packets. The link's state ``state[0]`` counts the
packets of the outage still to lose. Its long-run loss is
``length start / (1 + (length - 1) start)`` (a renewal argument: a cycle is a geometric
run of good packets, mean ``(1 - start) / start``, then ``length`` lost).
"""

from __future__ import annotations

from typing import Any

import numba
import numpy as np
from pydantic import Field

from platoonlab.comms import loss_model, rng
from platoonlab.config import LossParams, Probability


class OutageParams(LossParams):
    start: Probability = Field(description="probability that a packet starts an outage")
    length: int = Field(ge=1, le=10_000, description="packets lost per outage")


@loss_model("outage", OutageParams)
@numba.njit(cache=True)
def outage(
    params: Any, state: Any, seed: np.uint64, link: int, counter: int, distance: float
) -> bool:
    if state[0] > 0.0:
        state[0] -= 1.0
        return True
    if rng.uniform(seed, rng.LOSS * rng.STREAM_STRIDE + link, counter) < params[0]:
        state[0] = params[1] - 1.0
        return True
    return False
