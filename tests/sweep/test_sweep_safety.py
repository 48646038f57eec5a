"""The safety supervisor's claim over a sweep of the paper's scenario (issue 18, item 1).

``examples/sweep_safety.toml`` sweeps packet loss, delay jitter and the leader's brake (up
to the supervisor's assumption (A2), ``-pred_decel``) on ``examples/collision_brake_safe.toml``,
with the supervisor on and off. The claim (``platoonlab.step.safety``): with it on no run's
gap falls below ``safety.standstill``; the simulator's plant is the exact model of the
proof, so the only slack is rounding (1e-9 m). With it off the same runs collide, so the
check can fail. The test runs the corners of the example's axes, once each.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import pandas as pd
import pytest

from platoonlab.sweep import make_executor, parse_sweep, run_sweep

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "sweep_safety.toml"


@pytest.mark.slow
def test_the_supervisor_keeps_the_gap_over_the_example_sweep(tmp_path: Path) -> None:
    doc = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    doc["repetitions"] = 1
    doc["axes"] = {path: [values[0], values[-1]] for path, values in doc["axes"].items()}
    spec = parse_sweep(doc, source=EXAMPLE)
    frame: pd.DataFrame = run_sweep(spec, tmp_path / "out", make_executor("serial")).frame
    assert len(frame) == 2**4
    assert frame["error"].isna().all()
    on, off = frame[frame["safety.enabled"]], frame[~frame["safety.enabled"]]
    d_min = spec.base.safety.standstill
    assert (on["min_gap"] >= d_min - 1e-9).all(), on[["min_gap", "comms.loss"]]
    assert not on["collided"].any()
    assert (on["interventions"] > 0).all()
    assert off["collided"].all(), off[["collided", "leader.segments[1].value"]]


def test_fixed_changes_the_base_with_a_table(tmp_path: Path) -> None:
    doc = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    spec = parse_sweep(doc, source=EXAMPLE)
    jitter = spec.base.comms.jitter
    assert jitter is not None
    assert jitter.dist == "uniform"
    run = next(iter(spec.runs))
    assert spec.config_for(run).comms.jitter is not None


@pytest.mark.parametrize(
    ("fixed", "message"),
    [
        ({"comms.jiter": {"dist": "uniform", "max": 0.1}}, "fixed: "),
        ({"comms.jitter": {"dist": "uniform", "max": -1.0}}, "fixed: comms.jitter.max"),
    ],
)
def test_a_bad_fixed_change_is_one_line(fixed: dict[str, object], message: str) -> None:
    from platoonlab.errors import ConfigError

    doc = tomllib.loads(EXAMPLE.read_text(encoding="utf-8"))
    doc["fixed"] = fixed
    with pytest.raises(ConfigError) as err:
        parse_sweep(doc, source=EXAMPLE)
    assert str(err.value).startswith(message), str(err.value)
    assert "\n" not in str(err.value)
