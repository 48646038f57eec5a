"""Gilbert–Elliott loss (Gilbert 1960, Elliott 1963): a two-state Markov chain per link.

The packet is lost with ``loss_bad`` or ``loss_good`` according to the current state,
then the state moves good→bad with ``p_gb`` or bad→good with ``p_bg``. Its stationary loss
probability is ``(p_bg loss_good + p_gb loss_bad) / (p_gb + p_bg)`` and its mean burst
(in the bad state) lasts ``1 / p_bg`` packets. Parameters ``(p_gb, p_bg, loss_good,
loss_bad)``; state ``state[0]``: 1 in the bad state. Every link starts in the good state.
"""

# ruff: noqa: ARG001  (every draw takes the registry's whole signature, LOSS_SIGNATURE)
from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab.comms import rng
from platoonlab.comms.models import loss_model
from platoonlab.config.comms import GilbertElliott
from platoonlab.jit import njit


@loss_model("gilbert-elliott", GilbertElliott)
@njit(cache=True)
def gilbert_elliott(
    params: Any,
    state: Any,
    seed: np.uint64,
    link: int,
    counter: int,
    distance: float,
) -> bool:
    """Is packet ``counter`` lost? Moves the link's state."""
    bad = state[0] != 0.0
    p = params[3] if bad else params[2]
    lost = rng.uniform(seed, rng.LOSS * rng.STREAM_STRIDE + link, counter) < p
    w = rng.uniform(seed, rng.LOSS_STATE * rng.STREAM_STRIDE + link, counter)
    if bad:
        if w < params[1]:
            state[0] = 0.0
    elif w < params[0]:
        state[0] = 1.0
    return bool(lost)
