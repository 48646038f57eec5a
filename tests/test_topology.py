"""Named topologies are constructors of neighbour sets (Zheng et al. 2014, fig. 2)."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from platoonlab import topology as topo
from platoonlab.errors import ConfigError


def test_named_topologies_of_five_vehicles() -> None:
    assert topo.pf(5).neighbors == ((), (0,), (1,), (2,), (3,))
    assert topo.plf(5).neighbors == ((), (0,), (1, 0), (2, 0), (3, 0))
    assert topo.bd(5).neighbors == ((), (0, 2), (1, 3), (2, 4), (3,))
    assert topo.bdl(5).neighbors == ((), (0, 2), (1, 3, 0), (2, 4, 0), (3, 0))
    assert topo.tpf(5).neighbors == ((), (0,), (1, 0), (2, 1), (3, 2))
    assert topo.tplf(5).neighbors == ((), (0,), (1, 0), (2, 1, 0), (3, 2, 0))


@given(n=st.integers(2, 30), r=st.integers(1, 29))
def test_mpf_listens_to_min_r_i_predecessors(n: int, r: int) -> None:
    t = topo.mpf(n, r)
    for i in range(1, n):
        # r_i = min(r, i) (the paper, after eq. control_input_with_uniform_delay: r_i <= i)
        assert t.predecessors(i) == tuple(range(i - 1, i - 1 - min(r, i), -1))
        assert t.successors(i) == ()
    assert t.predecessor_only
    assert t.is_mpf()


def test_tpf_is_mpf_with_two() -> None:
    assert topo.tpf(7).neighbors == topo.mpf(7, 2).neighbors


def test_listeners_and_links() -> None:
    t = topo.bd(4)
    assert t.listeners(1) == (2,)
    assert t.listeners(2) == (1, 3)
    assert set(t.links()) == {(0, 1), (2, 1), (1, 2), (3, 2), (2, 3)}
    assert not t.predecessor_only


@pytest.mark.parametrize(
    ("neighbors", "message"),
    [
        ({1: [0], 2: [2]}, "cannot be its own neighbour"),
        ({1: [0], 2: [5]}, "is not a vehicle"),
        ({1: [0]}, r"followers \[2\] are not listed"),
        ({1: [0], 2: []}, "has no neighbour"),
        ({1: [0, 0], 2: [1]}, "repeated neighbour"),
    ],
)
def test_explicit_errors(neighbors: dict[int, list[int]], message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        topo.explicit(3, neighbors)


def test_unknown_name() -> None:
    with pytest.raises(ConfigError, match="unknown topology 'ring'"):
        topo.make("ring", 4)
    with pytest.raises(ConfigError, match="required for topology 'mpf'"):
        topo.make("mpf", 4)
