"""Information-flow topologies as data: a neighbour set per vehicle.

Vehicle 0 is the leader and listens to nobody; vehicle ``i >= 1`` uses the states of the
vehicles in ``neighbors[i]``. The named topologies of Zheng et al., "Influence of
information flow topology on closed-loop stability of vehicle platoon with rigid
formation" (2014) -- PF, PLF, BD, BDL, TPF, TPLF -- and the paper's MPF with ``r``
predecessors are only constructors of that set, registered by name with :func:`topology`
(``platoon.topology`` names one). A user's topology is one function registered the same
way in a module outside platoonlab, named in the config as ``"file.py:fn"``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from platoonlab import plugins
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


def from_rule(n: int, rule: Callable[[int], Sequence[int]], name: str) -> Topology:
    """The topology in which follower ``i`` listens to ``rule(i)``: indices outside
    ``0..n-1``, ``i`` itself and repeats are dropped, so a rule may be written for the
    middle of the platoon (``[i - 1, i + 1]``) and still hold at its ends."""
    nbrs = [()] + [
        tuple(dict.fromkeys(j for j in rule(i) if 0 <= j < n and j != i)) for i in range(1, n)
    ]
    return Topology(name=name, neighbors=tuple(nbrs))


Constructor = Callable[..., Topology]
"""``fn(n) -> Topology``, or ``fn(n, r) -> Topology`` for a topology with ``r`` predecessors."""


@dataclass(frozen=True)
class TopologyKind:
    """A registered topology: its name, its constructor and whether it takes ``r``."""

    name: str
    build: Constructor
    predecessors: bool


_REGISTRY: dict[str, TopologyKind] = {}


def topology(name: str, *, predecessors: bool = False) -> Callable[[Constructor], Constructor]:
    """Decorator registering ``fn(n)`` (or ``fn(n, r)`` with ``predecessors=True``) as the
    topology ``platoon.topology = name``. A module outside platoonlab registers its own the
    same way; a config then names it ``"file.py:fn"`` or ``"package.module:fn"``."""

    def deco(fn: Constructor) -> Constructor:
        _REGISTRY[name] = TopologyKind(name=name, build=fn, predecessors=predecessors)
        fn.topology_name = name  # type: ignore[attr-defined]
        return fn

    return deco


@topology("pf")
def pf(n: int) -> Topology:
    """Predecessor following: ``i`` listens to ``i-1``."""
    return from_rule(n, lambda i: [i - 1], "pf")


@topology("plf")
def plf(n: int) -> Topology:
    """Predecessor-leader following: ``i-1`` and the leader."""
    return from_rule(n, lambda i: [i - 1, 0], "plf")


@topology("bd")
def bd(n: int) -> Topology:
    """Bidirectional: ``i-1`` and ``i+1``."""
    return from_rule(n, lambda i: [i - 1, i + 1], "bd")


@topology("bdl")
def bdl(n: int) -> Topology:
    """Bidirectional-leader: ``i-1``, ``i+1`` and the leader."""
    return from_rule(n, lambda i: [i - 1, i + 1, 0], "bdl")


@topology("tpf")
def tpf(n: int) -> Topology:
    """Two-predecessor following: ``i-1`` and ``i-2``."""
    return from_rule(n, lambda i: [i - 1, i - 2], "tpf")


@topology("tplf")
def tplf(n: int) -> Topology:
    """Two-predecessor-leader following: ``i-1``, ``i-2`` and the leader."""
    return from_rule(n, lambda i: [i - 1, i - 2, 0], "tplf")


@topology("mpf", predecessors=True)
def mpf(n: int, r: int) -> Topology:
    """Multiple-predecessor following: ``i-1, ..., i-r_i`` with ``r_i = min(r, i)``."""
    if r < 1:
        raise ConfigError(f"platoon.predecessors: must be >= 1, got {r}")
    return from_rule(n, lambda i: list(range(i - 1, i - 1 - min(r, i), -1)), "mpf")


EXPLICIT = "explicit"
"""The name of a topology given vehicle by vehicle (``platoon.neighbors``)."""


def known() -> tuple[str, ...]:
    """The names ``platoon.topology`` accepts (the registered ones and ``explicit``)."""
    return (*_REGISTRY, EXPLICIT)


def _unknown(name: str) -> ConfigError:
    return ConfigError(
        f"platoon.topology: unknown topology {name!r} (known: {', '.join(known())},"
        " or 'module:fn' / 'file.py:fn')"
    )


def lookup(name: str, base_dir: Path | None = None) -> TopologyKind:
    """The registered topology ``name``, or the one a ``"file.py:fn"`` reference registers."""
    if name in _REGISTRY:
        return _REGISTRY[name]
    if not plugins.is_reference(name):
        raise _unknown(name)
    fn = plugins.load_object(name, base_dir, "platoon.topology")
    registered = getattr(fn, "topology_name", None)
    if not isinstance(registered, str) or registered not in _REGISTRY:
        raise ConfigError(
            f"platoon.topology: {name!r} is not a registered topology"
            ' (decorate it with @platoonlab.topology.topology("name"))'
        )
    return _REGISTRY[registered]


def is_known(name: str) -> bool:
    """True for a registered name, ``explicit`` or a reference (checked when built)."""
    return name in _REGISTRY or name == EXPLICIT or plugins.is_reference(name)


def explicit(n: int, neighbors: Mapping[int, Sequence[int]]) -> Topology:
    """A topology given vehicle by vehicle; every follower must be listed."""
    for i in neighbors:
        if not 1 <= i < n:
            raise ConfigError(f"platoon.neighbors.{i}: not a follower (1..{n - 1})")
    missing = [i for i in range(1, n) if i not in neighbors]
    if missing:
        raise ConfigError(f"platoon.neighbors: followers {missing} are not listed")
    return Topology(name=EXPLICIT, neighbors=((), *(tuple(neighbors[i]) for i in range(1, n))))


def make(
    name: str, n: int, predecessors: int | None = None, base_dir: Path | None = None
) -> Topology:
    """Construct the topology ``name`` (registered, or ``"file.py:fn"`` relative to
    ``base_dir``) for ``n`` vehicles; one that takes ``r`` needs ``predecessors``."""
    kind = lookup(name, base_dir)
    if kind.predecessors:
        if predecessors is None:
            raise ConfigError(f"platoon.predecessors: required for topology {kind.name!r}")
        built = kind.build(n, predecessors)
    else:
        if predecessors is not None:
            raise ConfigError(
                f"platoon.predecessors: only with a topology of r predecessors (mpf),"
                f" got {kind.name!r}"
            )
        built = kind.build(n)
    if not isinstance(built, Topology) or built.vehicles != n:
        raise ConfigError(
            f"platoon.topology: {name!r} must return a Topology of {n} vehicles, got {built!r}"
        )
    return built
