"""Leader profiles from [[leader.segments]] (issue 3's definitions)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from platoonlab.config import parse
from platoonlab.errors import InputError
from platoonlab.scenario import SEGMENTS, leader_profile, read_trajectory, time_grid

BASE = {
    "platoon": {"vehicles": 2, "topology": "pf"},
    "vehicle": {"tau": 0.9},
    "spacing": {"headway": 0.78, "standstill": 0.6},
    "controller": {"kind": "linear", "kp": 0.1, "kv": 0.61, "ka": 0.41},
    "sim": {"duration": 20.0, "dt": 0.5},
}


def profile(segments: list[dict[str, object]], source: Path | None = None) -> np.ndarray:
    return leader_profile(parse({**BASE, "leader": {"segments": segments}}, source)).u


def test_every_config_kind_is_registered() -> None:
    from platoonlab.config import SEGMENT_KINDS

    # Every built-in kind has its profile; a user's kinds (tests/extensions registers a toy
    # in this process) join the same registry.
    assert set(SEGMENT_KINDS) <= set(SEGMENTS)


def test_step_with_and_without_end() -> None:
    u = profile(
        [
            {"kind": "step", "start": 5.0, "end": 10.0, "value": 0.1},
            {"kind": "step", "start": 15.0, "value": -0.2},
        ]
    )
    t = time_grid(20.0, 0.5)
    expected = np.where((t >= 5) & (t < 10), 0.1, 0.0) + np.where(t >= 15, -0.2, 0.0)
    np.testing.assert_allclose(u, expected)


def test_ramp_hold_and_release() -> None:
    t = time_grid(20.0, 0.5)
    u = profile([{"kind": "ramp", "start": 2.0, "end": 6.0, "value": 1.0}])
    np.testing.assert_allclose(u, np.clip((t - 2.0) / 4.0, 0.0, 1.0))
    u = profile([{"kind": "ramp", "start": 2.0, "end": 6.0, "value": 1.0, "hold": False}])
    assert u[t == 5.0][0] == pytest.approx(0.75)
    assert np.all(u[t > 6.0] == 0.0)


def test_paper_disturbance_is_a_negative_half_sine() -> None:
    # u_0 = A_d sin(ω0 t + π) for half a cycle, A_d = 0.25 (table two_pf_parameters)
    t = time_grid(20.0, 0.5)
    u = profile([{"kind": "half-sine", "start": 15.0, "amplitude": -0.25, "omega": 1.0}])
    inside = (t >= 15.0) & (t < 15.0 + math.pi)
    np.testing.assert_allclose(u[inside], 0.25 * np.sin((t[inside] - 15.0) + math.pi), atol=1e-15)
    assert np.all(u[~inside] == 0.0)
    assert np.all(u[inside] <= 0.0)


def test_sine_with_phase_and_end() -> None:
    t = time_grid(20.0, 0.5)
    u = profile(
        [{"kind": "sine", "start": 1.0, "end": 9.0, "amplitude": 2.0, "omega": 0.5, "phase": 0.3}]
    )
    on = (t >= 1.0) & (t < 9.0)
    np.testing.assert_allclose(u[on], 2.0 * np.sin(0.5 * (t[on] - 1.0) + 0.3))
    assert np.all(u[~on] == 0.0)


def test_brake_to_stop_is_left_to_the_engine() -> None:
    cfg = parse(
        {
            **BASE,
            "leader": {
                "segments": [
                    {"kind": "brake-to-stop", "start": 12.0, "value": -0.5},
                    {"kind": "brake-to-stop", "start": 8.0, "value": -0.3},
                ]
            },
        }
    )
    prof = leader_profile(cfg)
    assert (prof.brake_start, prof.brake_value) == (8.0, -0.3)
    assert np.all(prof.u == 0.0)


def test_trajectory_replays_acceleration_or_speed(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("t,a\n0,0\n4,1\n8,1\n", encoding="utf-8")
    (tmp_path / "v.csv").write_text("t,v\n0,0\n10,5\n", encoding="utf-8")
    src = tmp_path / "cfg.toml"
    t = time_grid(20.0, 0.5)
    u = profile([{"kind": "trajectory", "file": "a.csv", "start": 2.0}], source=src)
    np.testing.assert_allclose(u, np.interp(t - 2.0, [0, 4, 8], [0, 1, 1], left=0, right=0))
    u = profile([{"kind": "trajectory", "file": "v.csv", "column": "v"}], source=src)
    np.testing.assert_allclose(u[t <= 10.0], 0.5)  # dv/dt of a straight line
    assert np.all(u[t > 10.0] == 0.0)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "no data rows"),
        ("t,a\n", "no data rows"),
        ("t,b\n0,1\n1,2\n", "needs a column 'a'"),
        ("t,a\n0,1\n0,2\n", "must increase"),
        ("t,a\n0,nan\n1,2\n", "finite"),
        ("t,a\n0,1\n1,\n", "must be numbers"),
    ],
)
def test_malformed_trajectory_is_an_input_error(tmp_path: Path, text: str, message: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(InputError, match=message):
        read_trajectory(path, "a")


def test_time_grid_includes_the_end() -> None:
    t = time_grid(60.0, 0.01)
    assert len(t) == 6001
    assert t[-1] == pytest.approx(60.0)
