"""Distance-dependent loss: the packet error rate grows with the sender–receiver distance.

A packet sent over the distance ``d`` [m] arrives with the probability of Nakagami-m
fading with m = 3, the closed form of Killat and Hartenstein ("An empirical model for
probability of packet reception in vehicular ad hoc networks", EURASIP Journal on Wireless
Communications and Networking, 2009, eq. 6), fitted there to IEEE 802.11p measurements::

    P_rx(d) = exp(-3 x^2) (1 + 3 x^2 + 9/2 x^4),    x = d / R

with ``R`` the communication range (``loss_params.range``): P_rx = 0.999 at R/4, 0.960 at
R/2, 0.423 at R, 5.2e-4 at 2R. The distance is ``|p_sender - p_receiver|`` (front bumpers)
when the packet is sent, so in a platoon the farther predecessors of MPF, and the leader of
PLF, lose more than the predecessor. Packets are independent given their distances.
"""

# ruff: noqa: ARG001  (every draw takes the registry's whole signature, LOSS_SIGNATURE)
from __future__ import annotations

import math
from typing import Any

import numpy as np

from platoonlab.comms import rng
from platoonlab.comms.models import loss_model
from platoonlab.config.comms import DistanceLoss
from platoonlab.jit import njit


@njit(cache=True)
def reception(distance: float, reach: float) -> float:
    """P_rx of a packet sent over ``distance`` [m] with range ``reach`` [m]."""
    x2 = (distance / reach) ** 2
    # the product rounds above 1 by an ulp for small x: kept a probability
    return min(1.0, math.exp(-3.0 * x2) * (1.0 + 3.0 * x2 + 4.5 * x2 * x2))


@loss_model("distance", DistanceLoss)
@njit(cache=True)
def distance_loss(
    params: Any,
    state: Any,
    seed: np.uint64,
    link: int,
    counter: int,
    distance: float,
) -> bool:
    """Lost with probability ``1 - P_rx(distance)``, range ``params[0]``."""
    p_loss = 1.0 - reception(abs(distance), params[0])
    return bool(rng.uniform(seed, rng.LOSS * rng.STREAM_STRIDE + link, counter) < p_loss)
