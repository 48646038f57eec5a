"""A sweep of maneuver runs: each run is stepped on its own and has the maneuver columns."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from platoonlab.sweep import make_executor, parse_sweep, run_sweep

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
pytestmark = pytest.mark.slow


def test_a_sweep_over_a_maneuver_rate_runs_and_reports_the_maneuver(tmp_path: Path) -> None:
    spec = parse_sweep(
        {
            "base": str(EXAMPLES / "leave_middle.toml"),
            "axes": {"maneuvers[0].rate": [0.5, 1.0]},
            "fixed": {"sim.duration": 45.0},
            "plot": {"x": "maneuvers[0].rate", "metric": "maneuver_time"},
        }
    )
    frame = run_sweep(spec, tmp_path / "out", make_executor("serial")).frame
    rows = frame.sort_values("maneuvers[0].rate")
    assert rows["error"].isna().all(), rows["error"].tolist()
    assert (rows["maneuvers_done"] == 1).all()
    assert not rows["collided"].any()
    # a slower closing takes longer, and the maneuver is the run's (from start to DONE)
    slow, fast = rows["maneuver_time"].to_numpy()
    assert np.isfinite(fast)
    assert slow > fast > 0.0
