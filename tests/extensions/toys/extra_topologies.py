"""Two topologies from outside platoonlab, registered with ``@topology``.

``alternate``: odd followers listen to their predecessor, even ones to their two
predecessors. ``window``: follower i listens to the ``r`` vehicles ahead and the ``r``
behind (a bidirectional window; ``platoon.predecessors`` gives r).
"""

from __future__ import annotations

from platoonlab.topology import Topology, from_rule, topology


@topology("alternate")
def alternate(n: int) -> Topology:
    return from_rule(n, lambda i: [i - 1] if i % 2 else [i - 1, i - 2], "alternate")


@topology("window", predecessors=True)
def window(n: int, r: int) -> Topology:
    return from_rule(n, lambda i: [*range(i - r, i), *range(i + 1, i + r + 1)], "window")


def not_registered(n: int) -> Topology:
    return from_rule(n, lambda i: [i - 1], "not_registered")
