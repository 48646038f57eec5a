"""Bernoulli loss: every packet is lost independently with probability ``loss``.

The engines keep an inline fast path for it (:func:`platoonlab.comms.kernel.bernoulli_loss_keyed`,
the same draw); this registered draw is the one the runtime's network emulation and any
generic caller use.
"""

# ruff: noqa: ARG001  (every draw takes the registry's whole signature, LOSS_SIGNATURE)
from __future__ import annotations

from typing import Any

import numpy as np

from platoonlab.comms import rng
from platoonlab.comms.models import loss_model
from platoonlab.jit import njit


def _pack(link: Any) -> tuple[float, ...]:
    return (float(link.loss),)


@loss_model("bernoulli", None, pack=_pack)
@njit(cache=True)
def bernoulli(
    params: Any,
    state: Any,
    seed: np.uint64,
    link: int,
    counter: int,
    distance: float,
) -> bool:
    """Lost with probability ``params[0]``."""
    if params[0] <= 0.0:
        return False
    return bool(rng.uniform(seed, rng.LOSS * rng.STREAM_STRIDE + link, counter) < params[0])
