"""Counter-based random numbers for the compiled engine.

Every draw is a pure function of ``(seed, stream, counter)`` (the SplitMix64 finaliser of
Steele, Lea & Flood, "Fast splittable pseudorandom number generators", OOPSLA 2014), so a
run's draws do not depend on how many runs share a batch or in what order they are
stepped: a batch of one equals a single run to the last bit, and runs with different
seeds get independent streams. A stream names what is drawn (loss of link 3, jitter of
link 3, speed noise of vehicle 2, ...), the counter when (step or packet number).
"""

from __future__ import annotations

import math

import numpy as np

from platoonlab.jit import njit

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_TWO_M53 = 2.0**-53

# Stream kinds (stream = kind * STREAM_STRIDE + index).
STREAM_STRIDE = 1 << 20
LOSS = 1
LOSS_STATE = 2
JITTER = 3
GAP_NOISE = 4
SPEED_NOISE = 5
ACCEL_NOISE = 6


@njit(cache=True, inline="always")
def _mix(z: np.uint64) -> np.uint64:
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(cache=True, inline="always")
def stream_key(seed: np.uint64, stream: int) -> np.uint64:
    """The part of a draw that depends only on ``(seed, stream)``: compute it once per run
    and stream, then draw with :func:`uniform_keyed`."""
    return _mix(seed + np.uint64(stream) * _GOLDEN)


@njit(cache=True, inline="always")
def uniform_keyed(key: np.uint64, counter: int) -> float:
    """The U[0, 1) draw number ``counter`` of the stream keyed by :func:`stream_key`."""
    z = _mix(key ^ (np.uint64(counter) * _GOLDEN + _GOLDEN))
    # 53 bits fit an int64, whose conversion to float is one instruction (uint64's is not)
    return float(np.int64(z >> _S11)) * _TWO_M53


@njit(cache=True, inline="always")
def uniform(seed: np.uint64, stream: int, counter: int) -> float:
    """A U[0, 1) draw for ``(seed, stream, counter)``."""
    return uniform_keyed(stream_key(seed, stream), counter)


@njit(cache=True, inline="always")
def normal(seed: np.uint64, stream: int, counter: int) -> float:
    """A standard normal draw (Box–Muller on two uniforms of the same stream)."""
    u1 = 1.0 - uniform(seed, stream, 2 * counter)  # (0, 1]
    u2 = uniform(seed, stream, 2 * counter + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


def run_seed(seed: int, run: int = 0) -> np.uint64:
    """The engine seed of run ``run`` of a Monte-Carlo family with ``comms.seed = seed``."""
    z = np.uint64(seed % (1 << 64))
    if run:
        z = np.uint64((int(z) * 0x9E3779B97F4A7C15 + run) % (1 << 64))
    return z
