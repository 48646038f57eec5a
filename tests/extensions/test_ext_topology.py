"""A topology from outside the package: one function registered with ``@topology``, named
in the config as ``"file.py:fn"``, through ``check``, ``simulate`` and ``analyze``."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_contract import assert_one_line_error, example, run_in_process, write_config

from platoonlab import topology as topo
from platoonlab.config import load_config
from platoonlab.errors import ConfigError
from platoonlab.sim import simulate


def doc_with(platoon: dict[str, object], duration: float = 30.0) -> dict[str, object]:
    doc = example("paper_tpf.toml")
    doc["platoon"] = platoon
    doc["sim"] = {**doc["sim"], "duration": duration}  # type: ignore[dict-item]
    return doc


def test_builtins_are_registered_the_same_way() -> None:
    assert set(topo.known()) >= {"pf", "plf", "bd", "bdl", "tpf", "tplf", "mpf", "explicit"}
    assert topo.lookup("mpf").predecessors
    assert not topo.lookup("pf").predecessors
    assert topo.make("mpf", 5, 2).neighbors == topo.mpf(5, 2).neighbors


@pytest.mark.timeout(300)
def test_a_user_topology_is_checked_simulated_and_analysed(tmp_path: Path, toys: Path) -> None:
    ref = f"{toys}/extra_topologies.py:alternate"
    path = write_config(tmp_path, doc_with({"vehicles": 5, "topology": ref}))
    config = load_config(path)
    assert config.topology.name == "alternate"
    assert config.topology.neighbors == ((), (0,), (1, 0), (2,), (3, 2))

    run = run_in_process(["check", path])
    assert run.code == 0, run.describe()
    assert "valid" in run.stdout

    run = run_in_process(
        ["simulate", path, "-o", tmp_path / "out", "--no-plots", "--format", "csv"]
    )
    assert run.code == 0, run.describe()
    assert (tmp_path / "out" / "trajectory.csv").is_file()
    res = simulate(config)
    assert not res.collisions
    assert np.all(np.isfinite(res.spacing_error[:, 1:]))

    run = run_in_process(["analyze", path, "--json"])
    assert run.code == 0, run.describe()
    assert '"internally_stable": true' in run.stdout


def test_a_topology_with_r_takes_platoon_predecessors(tmp_path: Path, toys: Path) -> None:
    ref = f"{toys}/extra_topologies.py:window"
    config = load_config(
        write_config(tmp_path, doc_with({"vehicles": 5, "topology": ref, "predecessors": 2}))
    )
    assert config.topology.neighbors[2] == (0, 1, 3, 4)
    assert config.topology.neighbors[4] == (2, 3)
    with pytest.raises(
        ConfigError, match=r"^platoon\.predecessors: required for topology 'window'"
    ):
        load_config(write_config(tmp_path, doc_with({"vehicles": 5, "topology": ref})))


@pytest.mark.parametrize(
    ("topology", "message"),
    [
        ("ring", "platoon.topology: unknown topology 'ring' (known: pf, plf, bd"),
        ("{toys}/extra_topologies.py:not_registered", "is not a registered topology"),
        ("{toys}/extra_topologies.py:missing", "has no 'missing'"),
        ("{toys}/no_such_file.py:fn", "does not exist"),
    ],
    ids=["unknown-name", "not-registered", "no-such-function", "no-such-file"],
)
def test_a_bad_topology_is_one_line(
    tmp_path: Path, toys: Path, topology: str, message: str
) -> None:
    doc = doc_with({"vehicles": 4, "topology": topology.format(toys=toys)})
    run = run_in_process(["check", write_config(tmp_path, doc)])
    assert_one_line_error(run, message)


def test_predecessors_on_a_topology_without_r_is_refused(tmp_path: Path, toys: Path) -> None:
    ref = f"{toys}/extra_topologies.py:alternate"
    doc = doc_with({"vehicles": 4, "topology": ref, "predecessors": 2})
    run = run_in_process(["check", write_config(tmp_path, doc)])
    assert_one_line_error(run, "platoon.predecessors: only with a topology of r predecessors")
