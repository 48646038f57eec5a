"""A test-only jitter model: an adversarial delay that switches between the extremes.

The extra delay of packet ``k`` is ``+extra`` or ``-extra`` [s] (the packet's total delay
``max(0, Δ ± extra)``), in blocks of ``|dwell|`` packets:

- ``dwell > 0``: a square wave, ``+extra`` on odd blocks, so the delay's period is
  ``2 dwell`` beacon periods (chosen near the loop's resonance by the soundness tests);
- ``dwell < 0``: a random telegraph, each block's sign a fair coin keyed by the run's seed,
  the link and the block (a random dwell of ``|dwell|`` packets or a multiple of it).

It registers as an unknown model to :mod:`platoonlab.analysis.robust_delay`, which takes
such a jitter's extra delay in ``±span`` with ``span = extra``: exactly the two values
drawn here, so the pattern sits on the extremes of the interval the test analyses.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numba
import numpy as np
from pydantic import Field

from platoonlab.comms import jitter_model, rng
from platoonlab.config import Delay, JitterSection

NAME = "switching"


class SwitchingJitter(JitterSection):
    dist: Literal["switching"]
    extra: Delay
    dwell: float = Field(description="packets per block; < 0: random sign per block")


@jitter_model(NAME, SwitchingJitter, span=lambda par: par[0])
@numba.njit(cache=True)
def switching(params: Any, seed: np.uint64, link: int, counter: int) -> float:
    dwell = params[1]
    block = math.floor(counter / max(abs(dwell), 1.0))
    if dwell > 0:
        high = block % 2 == 1
    else:
        high = rng.uniform(seed, rng.JITTER * rng.STREAM_STRIDE + link, block) < 0.5
    return params[0] if high else -params[0]
