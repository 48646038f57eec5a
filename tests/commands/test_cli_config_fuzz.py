"""Hypothesis: mutated example configs never break the CLI's contract (issue 12).

Starting from ``examples/paper_tpf.toml`` and ``examples/paper_tpf_platform.toml``, a few
keys are dropped or replaced by values of the wrong type, non-finite, huge or negative
numbers, or unicode; a unicode key may be added. Every run exits 0, 1 or 2, never with a
traceback or a warning, and an exit 2 is one ``platoonlab:`` line. ``analyze`` runs no
simulation; ``simulate`` runs a short one under a small memory limit.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
from cli_contract import (
    assert_contract,
    example,
    files_under,
    run_in_process,
    run_process,
    write_config,
)
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

EXAMPLES = ("paper_tpf.toml", "paper_tpf_platform.toml")

HUGE = (1e19, -1e19, 1.8e19, 2**63 - 1, -(2**63), 1e308, 1e9, 65, 301, 10**6)
NON_FINITE = (float("inf"), float("-inf"), float("nan"))
NEGATIVE = (-1, -0.5, -1e-9, -1e6)
ODD = (0, 0.0, True, "x", "∞", [], {}, [1.0, 2.0], {"ключ": 1})


def _leaves(node: Any, path: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every key path of a document (tables and array items included)."""
    out: list[tuple[Any, ...]] = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for key, value in items:
        out.append((*path, key))
        out.extend(_leaves(value, (*path, key)))
    return out


def _parent(doc: Any, path: tuple[Any, ...]) -> Any:
    node = doc
    for key in path[:-1]:
        node = node[key]
    return node


values = st.one_of(
    st.sampled_from(HUGE + NON_FINITE + NEGATIVE + ODD),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.text(max_size=8),
)
mutation = st.tuples(
    st.sampled_from(("drop", "set", "add")),
    st.integers(0, 10**6),
    values,
    st.text(min_size=1, max_size=6),
)


@st.composite
def mutated(draw: st.DrawFn) -> dict[str, Any]:
    doc = copy.deepcopy(example(draw(st.sampled_from(EXAMPLES))))
    for kind, pick, value, new_key in draw(st.lists(mutation, min_size=1, max_size=3)):
        paths = _leaves(doc)
        if not paths:
            break
        path = paths[pick % len(paths)]
        parent = _parent(doc, path)
        key = path[-1]
        if kind == "drop":
            del parent[key]
        elif kind == "set":
            parent[key] = copy.deepcopy(value)
        elif isinstance(parent, dict):
            parent[new_key] = copy.deepcopy(value)
    return doc


def _shorten(doc: dict[str, Any]) -> dict[str, Any]:
    """At most 2 simulated seconds (simulate's fuzzing is about inputs, not long runs)."""
    sim = doc.get("sim")
    if isinstance(sim, dict):
        duration = sim.get("duration")
        if isinstance(duration, float | int) and not isinstance(duration, bool):
            sim["duration"] = duration if math.isnan(duration) else min(duration, 2.0)
    return doc


FUZZ = settings(
    deadline=None,
    max_examples=150,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
)


@pytest.mark.slow  # 150 analyses, a third of them sampled (the platform config: ~17 s CPU each)
@pytest.mark.timeout(900)
@FUZZ
@given(doc=mutated())
def test_analyze_keeps_the_contract(tmp_path: Path, doc: dict[str, Any]) -> None:
    config = write_config(tmp_path, doc)
    assert_contract(run_in_process(["analyze", config, "--json"]))


@pytest.mark.slow
@pytest.mark.timeout(1800)
@settings(FUZZ, max_examples=12)
@given(doc=mutated())
def test_simulate_keeps_the_contract(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, doc: dict[str, Any]
) -> None:
    monkeypatch.setenv("PLATOONLAB_MEMORY_LIMIT", str(200e6))
    config = write_config(tmp_path, _shorten(doc))
    out = tmp_path / "out"
    run = run_in_process(["simulate", config, "-o", out, "--no-plots", "--format", "csv"])
    assert_contract(run)
    if run.code == 2:
        assert not out.exists() or files_under(out) <= {
            Path("trajectory.csv"),
            Path("summary.json"),
        }  # a folder left by an earlier successful example of the same tmp_path


@pytest.mark.timeout(600)
@settings(FUZZ, max_examples=4)
@given(doc=mutated())
def test_as_processes(tmp_path: Path, doc: dict[str, Any]) -> None:
    config = write_config(tmp_path, doc)
    assert_contract(run_process(["analyze", config], timeout=300))
