"""The plot contract: every result's ``.plot()`` draws and returns figures and writes
nothing; :func:`platoonlab.plot.save` is the one call that writes files.

Each ``.plot()`` runs in an empty working directory beside an empty result folder, and both
must stay empty (a figure written "next to the results" or into the cwd would show up).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure

from platoonlab import load_config
from platoonlab.analysis import analyze
from platoonlab.analysis.criteria import StringCriterion
from platoonlab.analysis.design import Point, RegionSlice
from platoonlab.analysis.maps import parse_axis, stability_map
from platoonlab.config import Config
from platoonlab.sim import simulate
from platoonlab.sweep import SweepResult

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"
SIM_FIGURES = ["distance_travelled", "states", "spacing_error", "leader_input_command"]


@pytest.fixture(scope="module")
def paper() -> Config:
    return load_config(PAPER)


@pytest.fixture
def empty_cwd(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty working directory; the test asserts it is still empty at the end."""
    cwd = tmp_path / "cwd"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    return cwd


def _files(folder: Path) -> list[Path]:
    return sorted(p for p in folder.rglob("*") if p.is_file())


def test_simulation_plot_returns_the_commands_figures(paper: Config, empty_cwd: Path) -> None:
    result = simulate(paper.replace({"sim.duration": 6.0}))
    figures = result.plot()
    assert list(figures) == SIM_FIGURES  # the file stems simulate writes
    assert all(isinstance(f, Figure) for f in figures.values())
    assert _files(empty_cwd) == []


def test_analysis_plot_returns_one_figure(paper: Config, empty_cwd: Path) -> None:
    fig = analyze(paper).plot()
    assert isinstance(fig, Figure)
    assert "magnitude-frequency" in fig.get_suptitle()
    assert fig.dpi == 150  # analyze --plot's resolution, carried by the figure
    assert _files(empty_cwd) == []


def test_map_plot_returns_one_figure(paper: Config, empty_cwd: Path) -> None:
    x = parse_axis("controller.kp=0.05:0.5:4")
    y = parse_axis("controller.kv=0.2:1.5:4", "--y")
    fig = stability_map(paper, x, y).plot()
    assert isinstance(fig, Figure)
    assert fig.axes[0].get_xlabel()
    assert _files(empty_cwd) == []


def _sweep(tmp_path: Path) -> SweepResult:
    rng = np.random.default_rng(3)
    loss, delay = np.meshgrid([0.0, 0.2, 0.4], [0.05, 0.2], indexing="ij")
    frame = pd.DataFrame(
        {
            "comms.loss": np.repeat(loss.ravel(), 2),
            "comms.delay": np.repeat(delay.ravel(), 2),
            "max_abs_spacing_error": rng.uniform(0.1, 2.0, 12),
        }
    )
    folder = tmp_path / "sweep"
    folder.mkdir()
    return SweepResult(frame=frame, path=folder / "results.parquet", computed=12, skipped=0)


@pytest.mark.parametrize("y", [None, "comms.delay"])
def test_sweep_plot_returns_a_figure_and_writes_nothing(
    tmp_path: Path, empty_cwd: Path, y: str | None
) -> None:
    result = _sweep(tmp_path)
    fig = result.plot("max_abs_spacing_error", "comms.loss", y)
    assert isinstance(fig, Figure)
    per_point = 2 if y else 4  # 2 repetitions per (loss, delay); 2 delays per loss
    assert fig.axes[0].get_title() == f"max_abs_spacing_error: 12 runs, {per_point} per point"
    assert _files(result.path.parent) == []  # not beside the table either
    assert _files(empty_cwd) == []
    assert result.figure_path("max_abs_spacing_error") == (
        result.path.parent / "max_abs_spacing_error.png"
    )


def test_region_plot_returns_a_figure(empty_cwd: Path) -> None:
    kp, kv = np.geomspace(0.01, 2.0, 5), np.linspace(0.01, 3.0, 4)
    feasible = np.zeros((kv.size, kp.size), dtype=bool)
    feasible[1:3, 1:4] = True
    region = RegionSlice(
        kp=kp,
        kv=kv,
        ka=0.4,
        h=0.5,
        feasible=feasible,
        stable=feasible | (np.arange(kp.size) < 2),
        design=Point(0.2, 1.0, 0.4, 0.5),
        original=Point(0.1, 0.61, 0.41, 0.78),
        criterion=StringCriterion.ALL,
    )
    fig = region.plot()
    assert isinstance(fig, Figure)
    assert fig.axes[0].get_title() == "Feasible gains at ka = 0.4, h = 0.5 s"
    assert _files(empty_cwd) == []
