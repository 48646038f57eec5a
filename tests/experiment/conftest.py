"""Synthetic platoons of known tau, delay, loss, noise and clock offsets, and their bags."""

from __future__ import annotations

from pathlib import Path

import pytest
from synth_platoon import (  # tests/experiment/ is on sys.path
    DELAY,
    DURATION,
    JITTER,
    LOSS,
    NOISE,
    OFFSETS,
    TAUS,
    Truth,
    platoon,
    record,
)

from platoonlab.config import Config, load_config
from platoonlab.experiment.tracks import Recording
from platoonlab.io.recording_writer import write_bag

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


@pytest.fixture(scope="session")
def paper() -> Config:
    return load_config(PAPER)


@pytest.fixture(scope="session")
def truth(paper: Config) -> Truth:
    return platoon(paper, duration=DURATION, taus=TAUS)


@pytest.fixture(scope="session")
def noisy(truth: Truth, paper: Config) -> tuple[Recording, dict[tuple[int, int], int]]:
    """A velocity-commanded ROS robot platoon with offsets, noise, dropouts and loss."""
    return record(
        truth,
        paper.topology.links(),
        offsets=OFFSETS,
        noise=NOISE,
        drop=0.05,
        delay=DELAY,
        jitter=JITTER,
        loss=LOSS,
        command_kind="speed",
    )


@pytest.fixture(scope="session", params=["ros1", "sqlite3", "mcap"])
def bag(
    request: pytest.FixtureRequest,
    tmp_path_factory: pytest.TempPathFactory,
    noisy: tuple[Recording, dict[tuple[int, int], int]],
) -> Path:
    """``noisy`` written as a ROS 1 bag, a rosbag2 sqlite3 and a rosbag2 MCAP bag."""
    name = {"ros1": "run.bag", "sqlite3": "run_sqlite3", "mcap": "run_mcap"}[request.param]
    return write_bag(noisy[0], tmp_path_factory.mktemp(request.param) / name, request.param)
