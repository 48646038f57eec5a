"""The engine's keyed Bernoulli draw is the same draw as the reference one."""

from __future__ import annotations

import numpy as np
from numba import njit

from platoonlab.comms import kernel as ch
from platoonlab.comms.rng import run_seed


@njit(cache=False)
def _both(seed: np.uint64, links: int, steps: int, p: float) -> tuple[int, int]:
    same = 0
    lost = 0
    for lk in range(links):
        key = ch.loss_key(seed, lk)
        for k in range(steps):
            ref = ch.bernoulli_loss(p, lk, seed, k)
            same += int(ch.bernoulli_loss_keyed(p, key, k) == ref)
            lost += int(ref)
    return same, lost


def test_keyed_bernoulli_loss_equals_bernoulli_loss() -> None:
    links, steps, p = 7, 20_000, 0.1
    for seed in (0, 1, 123456789, 2**63 + 5):
        same, lost = _both(run_seed(seed % 2**64), links, steps, p)
        assert same == links * steps
        # the draws are not degenerate: about p of the packets are lost (5 sigma)
        n = links * steps
        assert abs(lost - p * n) < 5 * (p * (1 - p) * n) ** 0.5
