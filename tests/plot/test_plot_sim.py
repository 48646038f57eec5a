"""simulate's figures: titles say what each panel is, vehicles get legend entries when few
and a colourbar when many."""

from __future__ import annotations

from pathlib import Path

import pytest
from figcheck import colorbar_labels, legend_labels

from platoonlab import load_config
from platoonlab.plot.sim import FIGURES
from platoonlab.sim import SimulationResult, simulate

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def _result(vehicles: int) -> SimulationResult:
    config = load_config(PAPER).replace({"platoon.vehicles": vehicles, "sim.duration": 8.0})
    return simulate(config)


@pytest.fixture(scope="module")
def few() -> SimulationResult:
    return _result(4)


@pytest.fixture(scope="module")
def many() -> SimulationResult:
    return _result(30)


def test_states_title_says_only_the_position_is_relative(few: SimulationResult) -> None:
    fig = FIGURES["states"](few)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles[0] == "Position relative to the leader"
    assert not any("relative" in t for t in titles[1:])
    assert fig.get_suptitle() == "States of each vehicle"


@pytest.mark.parametrize("name", ["distance_travelled", "states", "spacing_error"])
def test_few_vehicles_are_in_the_legend(few: SimulationResult, name: str) -> None:
    fig = FIGURES[name](few)
    labels = legend_labels(fig)
    assert {"vehicle 1", "vehicle 2", "vehicle 3"} <= set(labels)
    assert colorbar_labels(fig) == []


@pytest.mark.parametrize("name", ["distance_travelled", "states", "spacing_error"])
def test_many_vehicles_get_a_colourbar(many: SimulationResult, name: str) -> None:
    fig = FIGURES[name](many)
    assert colorbar_labels(fig) == ["vehicle i"]
    assert not any(label.startswith("vehicle ") for label in legend_labels(fig))
