"""Information-flow topologies as data: a neighbour set per vehicle.

Vehicle 0 is the leader and listens to nobody; vehicle ``i >= 1`` uses the states of the
vehicles in ``neighbors[i]``. The named topologies of Zheng et al., "Influence of
information flow topology on closed-loop stability of vehicle platoon with rigid
formation" (2014) -- PF, PLF, BD, BDL, TPF, TPLF -- and the paper's MPF with ``r``
predecessors are only constructors of that set.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

from platoonlab.errors import ConfigError


@dataclass(frozen=True)
class Topology:
    """Neighbour sets of a platoon of ``len(neighbors)`` vehicles (leader included)."""

    name: str
    neighbors: tuple[tuple[int, ...], ...]

    def __post_init__(self) -> None:
        n = len(self.neighbors)
        if n < 2:
            raise ConfigError(f"platoon.vehicles: must be >= 2, got {n}")
        if self.neighbors[0]:
            raise ConfigError("platoon.neighbors.0: the leader listens to nobody")
        for i, nbrs in enumerate(self.neighbors[1:], start=1):
            if not nbrs:
                raise ConfigError(f"platoon.neighbors.{i}: vehicle {i} has no neighbour")
            if len(set(nbrs)) != len(nbrs):
                raise ConfigError(f"platoon.neighbors.{i}: repeated neighbour in {list(nbrs)}")
            for j in nbrs:
                if j == i:
                    raise ConfigError(
                        f"platoon.neighbors.{i}: vehicle {i} cannot be its own neighbour"
                    )
                if not 0 <= j < n:
                    raise ConfigError(
                        f"platoon.neighbors.{i}: neighbour {j} is not a vehicle (0..{n - 1})"
                    )

    @property
    def vehicles(self) -> int:
        return len(self.neighbors)

    def predecessors(self, i: int) -> tuple[int, ...]:
        """Neighbours of ``i`` that drive ahead of it (``j < i``), nearest first."""
        return tuple(sorted((j for j in self.neighbors[i] if j < i), reverse=True))

    def successors(self, i: int) -> tuple[int, ...]:
        """Neighbours of ``i`` that drive behind it (``j > i``), nearest first."""
        return tuple(sorted(j for j in self.neighbors[i] if j > i))

    def listeners(self, j: int) -> tuple[int, ...]:
        """Vehicles that use the state of ``j`` (to whom ``j`` must send)."""
        return tuple(i for i, nbrs in enumerate(self.neighbors) if j in nbrs)

    @property
    def predecessor_only(self) -> bool:
        """True when every vehicle only listens to vehicles ahead (lower-triangular loop)."""
        return all(j < i for i, nbrs in enumerate(self.neighbors) for j in nbrs)

    def is_mpf(self) -> bool:
        """True when vehicle i listens exactly to i-1, ..., i-r_i (contiguous predecessors)."""
        return all(
            set(nbrs) == set(range(i - len(nbrs), i)) for i, nbrs in enumerate(self.neighbors)
        )

    def links(self) -> tuple[tuple[int, int], ...]:
        """All directed links ``(sender, receiver)``."""
        return tuple((j, i) for i, nbrs in enumerate(self.neighbors) for j in nbrs)


def _build(n: int, rule: Callable[[int], Sequence[int]], name: str) -> Topology:
    nbrs = [()] + [
        tuple(dict.fromkeys(j for j in rule(i) if 0 <= j < n and j != i)) for i in range(1, n)
    ]
    return Topology(name=name, neighbors=tuple(nbrs))


def pf(n: int) -> Topology:
    """Predecessor following: ``i`` listens to ``i-1``."""
    return _build(n, lambda i: [i - 1], "pf")


def plf(n: int) -> Topology:
    """Predecessor-leader following: ``i-1`` and the leader."""
    return _build(n, lambda i: [i - 1, 0], "plf")


def bd(n: int) -> Topology:
    """Bidirectional: ``i-1`` and ``i+1``."""
    return _build(n, lambda i: [i - 1, i + 1], "bd")


def bdl(n: int) -> Topology:
    """Bidirectional-leader: ``i-1``, ``i+1`` and the leader."""
    return _build(n, lambda i: [i - 1, i + 1, 0], "bdl")


def tpf(n: int) -> Topology:
    """Two-predecessor following: ``i-1`` and ``i-2``."""
    return _build(n, lambda i: [i - 1, i - 2], "tpf")


def tplf(n: int) -> Topology:
    """Two-predecessor-leader following: ``i-1``, ``i-2`` and the leader."""
    return _build(n, lambda i: [i - 1, i - 2, 0], "tplf")


def mpf(n: int, r: int) -> Topology:
    """Multiple-predecessor following: ``i-1, ..., i-r_i`` with ``r_i = min(r, i)``."""
    if r < 1:
        raise ConfigError(f"platoon.predecessors: must be >= 1, got {r}")
    return _build(n, lambda i: list(range(i - 1, i - 1 - min(r, i), -1)), "mpf")


NAMED: Mapping[str, Callable[[int], Topology]] = {
    "pf": pf,
    "plf": plf,
    "bd": bd,
    "bdl": bdl,
    "tpf": tpf,
    "tplf": tplf,
}
"""Registry of the named topologies that need only the platoon size."""


def explicit(n: int, neighbors: Mapping[int, Sequence[int]]) -> Topology:
    """A topology given vehicle by vehicle; every follower must be listed."""
    for i in neighbors:
        if not 1 <= i < n:
            raise ConfigError(f"platoon.neighbors.{i}: not a follower (1..{n - 1})")
    missing = [i for i in range(1, n) if i not in neighbors]
    if missing:
        raise ConfigError(f"platoon.neighbors: followers {missing} are not listed")
    return Topology(name="explicit", neighbors=((), *(tuple(neighbors[i]) for i in range(1, n))))


def make(name: str, n: int, predecessors: int | None = None) -> Topology:
    """Construct a named topology (``mpf`` needs ``predecessors``)."""
    if name == "mpf":
        if predecessors is None:
            raise ConfigError("platoon.predecessors: required for topology 'mpf'")
        return mpf(n, predecessors)
    try:
        return NAMED[name](n)
    except KeyError:
        known = ", ".join([*NAMED, "mpf", "explicit"])
        raise ConfigError(f"platoon.topology: unknown topology {name!r} (known: {known})") from None
