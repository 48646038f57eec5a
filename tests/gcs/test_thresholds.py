"""The GCS gap alarm: [runtime] gap_alarm, by default the smallest standstill distance."""

from __future__ import annotations

from pathlib import Path

import platoonlab
from platoonlab.gcs.platoon import default_thresholds

PAPER = Path(__file__).resolve().parents[2] / "examples" / "paper_tpf.toml"


def test_default_is_the_smallest_standstill_gap() -> None:
    config = platoonlab.load_config(PAPER)
    assert default_thresholds(config).gap_min == 0.6  # table two_pf_parameters: d = 0.6 m


def test_runtime_gap_alarm_overrides_it() -> None:
    config = platoonlab.load_config(PAPER).replace({"runtime.gap_alarm": 0.25})
    assert default_thresholds(config).gap_min == 0.25
