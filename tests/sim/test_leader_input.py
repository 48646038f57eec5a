"""The leader's command as an object: ``simulate(config, leader=...)`` (sim/leader.py).

A leader object replaces ``[[leader.segments]]``: the config's own profile given as an
object reproduces the config's run to the last bit, a profile of the same numbers as a
trajectory CSV reproduces the trajectory segment's run to the last bit, and the segments
(and their files) are not read at all. A bad object is one InputError line naming the
attribute.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from simcases import make

from platoonlab.config import Config
from platoonlab.errors import InputError, SimulationError
from platoonlab.scenario import LeaderProfile, leader_profile, time_grid
from platoonlab.sim import from_batch, run_batch, simulate

STATES = ("p", "v", "a", "u", "mode", "gap", "spacing_error")


def _short(**updates: Any) -> Config:
    """The paper's platoon over 20 s, with its brake-to-stop moved to 12 s."""
    segments = [
        {"kind": "step", "start": 2.0, "value": 0.3},
        {"kind": "half-sine", "start": 6.0, "amplitude": -0.25, "omega": 1.0},
        {"kind": "brake-to-stop", "start": 12.0, "value": -0.5},
    ]
    return make({"sim.duration": 20.0, **updates}, segments=segments)


def _equal(a: Any, b: Any) -> None:
    for name in STATES:
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


@dataclass(frozen=True)
class Command:
    """Not a LeaderProfile: any object with t, u, brake_start and brake_value will do."""

    t: list[float]
    u: list[float]
    brake_start: float = math.inf
    brake_value: float = 0.0


def test_the_configs_own_profile_as_an_object_gives_the_same_run_to_the_last_bit() -> None:
    cfg = _short(**{"comms.loss": 0.2, "sensors.speed_noise": 0.01})
    prof = leader_profile(cfg)
    assert math.isfinite(prof.brake_start)  # the brake-to-stop goes through the object too
    _equal(simulate(cfg, leader=prof), simulate(cfg))


def test_a_profile_equals_the_same_numbers_as_a_trajectory_segment(tmp_path: Path) -> None:
    base = _short()
    t = time_grid(base.sim.duration, base.sim.dt)
    u = 0.2 * np.sin(0.7 * t) + np.where(t > 9.0, -0.1, 0.0)
    rows = "".join(f"{float(ti)!r},{float(ui)!r}\n" for ti, ui in zip(t, u, strict=True))
    (tmp_path / "lead.csv").write_text("t,a\n" + rows, encoding="utf-8")
    from_file = base.replace(
        {"leader.segments": [{"kind": "trajectory", "file": str(tmp_path / "lead.csv")}]}
    )
    given = Command(t=list(t), u=list(u))
    _equal(simulate(base, leader=given), simulate(from_file))


def test_the_object_overrides_the_segments_and_their_files_are_not_read(tmp_path: Path) -> None:
    lead = tmp_path / "lead.csv"
    lead.write_text("t,a\n0,1\n10,1\n", encoding="utf-8")
    cfg = make({"sim.duration": 10.0}, segments=[{"kind": "trajectory", "file": str(lead)}])
    lead.unlink()  # the config checked it exists; the scenario would read it now
    with pytest.raises(InputError, match=r"lead\.csv: cannot read trajectory"):
        simulate(cfg)
    t = time_grid(10.0, cfg.sim.dt)
    res = simulate(cfg, leader=Command(t=list(t), u=[0.0] * t.size))
    # u_0 = 0 from rest: the leader stays where it is (eq. vehicel_model, a(0) = 0).
    np.testing.assert_array_equal(res.v[:, 0], 0.0)
    np.testing.assert_array_equal(res.p[:, 0], 0.0)


def test_a_brake_to_stop_given_by_the_object_stops_the_leader_and_holds_it() -> None:
    cfg = make({"sim.duration": 30.0, "sim.initial": {"speeds": [3.0] * 4}}, segments=[])
    t = time_grid(30.0, cfg.sim.dt)
    res = simulate(cfg, leader=Command(list(t), [0.0] * t.size, 5.0, -1.0))
    k5 = round(5.0 / cfg.sim.dt)
    np.testing.assert_array_equal(res.v[: k5 + 1, 0], 3.0)  # cruising until the brake
    rest = int(np.argmax(res.v[:, 0] == 0.0))
    assert 8.0 < res.t[rest] < 10.0  # 3 s of braking at 1 m/s^2 plus the lag
    np.testing.assert_array_equal(res.v[rest:, 0], 0.0)  # then held at rest
    assert np.all(np.diff(res.p[:, 0]) >= 0)  # never reverses


def test_runs_of_a_batch_take_their_own_leader_or_their_segments() -> None:
    cfg = _short()
    other = leader_profile(
        cfg.replace({"leader.segments": [{"kind": "step", "start": 1.0, "value": -0.2}]})
    )
    batch = run_batch([cfg, cfg], keep=True, leaders=[None, other])
    _equal(from_batch(cfg, batch, 0), simulate(cfg))
    _equal(from_batch(cfg, batch, 1), simulate(cfg, leader=other))
    with pytest.raises(SimulationError, match=r"^leaders: 1 given for 2 runs$"):
        run_batch([cfg, cfg], leaders=[other])
    with pytest.raises(InputError, match=r"^leaders\[1\]\.t: 11 samples"):
        run_batch([cfg, cfg], leaders=[None, Command([0.0] * 11, [0.0] * 11)])


def test_the_caller_may_change_its_arrays_afterwards() -> None:
    cfg = _short()
    prof = leader_profile(cfg)
    mine = LeaderProfile(prof.t.copy(), prof.u.copy(), prof.brake_start, prof.brake_value)
    first = simulate(cfg, leader=mine)
    mine.u[:] = 1.0  # the engine took its own copy when it checked the object
    _equal(simulate(cfg, leader=prof), first)


def _bad_cases() -> list[tuple[str, dict[str, Any], str]]:
    cfg = _short()
    t = time_grid(cfg.sim.duration, cfg.sim.dt)  # 2001 samples, dt = 0.01 s
    u = np.zeros_like(t)
    nan_u = u.copy()
    nan_u[7] = np.nan
    late = t.copy()
    late[1500] += 1e-3
    inf_t = t.copy()
    inf_t[3] = np.inf
    return [
        ("short u", {"u": u[:-1]}, r"^leader\.u: 2000 samples, the simulation grid has 2001 "),
        ("other dt", {"t": t[::2], "u": u[::2]}, r"^leader\.t: 1001 samples, .*sim\.dt = 0\.01 s"),
        ("nan in u", {"u": nan_u}, r"^leader\.u: must be finite, u\[7\] = nan$"),
        ("inf in t", {"t": inf_t}, r"^leader\.t: must be finite, t\[3\] = inf$"),
        (
            "off grid",
            {"t": late},
            r"^leader\.t: t\[1500\] = 15\.001 s, the simulation grid's is 15 s",
        ),
        (
            "2-d u",
            {"u": u[:, None]},
            r"^leader\.u: must be one-dimensional, has shape \(2001, 1\)$",
        ),
        ("text u", {"u": ["fast"] * t.size}, r"^leader\.u: must be an array of numbers$"),
        ("nan brake", {"brake_start": math.nan}, r"^leader\.brake_start: must be a time >= 0"),
        ("early brake", {"brake_start": -1.0}, r"^leader\.brake_start: .*got -1\.0$"),
        (
            "no decel",
            {"brake_start": 3.0, "brake_value": 0.5},
            r"^leader\.brake_value: must be a deceleration",
        ),
        ("bool brake", {"brake_value": True}, r"^leader\.brake_value: must be a number, got True$"),
    ]


@pytest.mark.parametrize(
    ("change", "match"), [c[1:] for c in _bad_cases()], ids=[c[0] for c in _bad_cases()]
)
def test_a_bad_leader_is_one_input_error_line(change: dict[str, Any], match: str) -> None:
    cfg = _short()
    good = leader_profile(cfg)
    bad = replace(good, **change)
    with pytest.raises(InputError, match=match) as info:
        simulate(cfg, leader=bad)
    assert "\n" not in str(info.value)


def test_an_object_without_a_command_names_what_it_lacks() -> None:
    @dataclass
    class NoBrake:
        t: Any
        u: Any

    cfg = _short()
    with pytest.raises(InputError, match=r"^leader: has no 'brake_start' \(a leader needs t, u,"):
        simulate(cfg, leader=NoBrake(time_grid(20.0, 0.01), np.zeros(2001)))  # type: ignore[arg-type]
