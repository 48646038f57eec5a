"""What Plexe can run (one line naming the key), the delayed feeding of u_{i-1}, and the
issue-15 scenario: a PF platoon of 6 from rest, PLOEG kp 0.25 kd 0.6, τ 0.6, h 1, with
and without a 0.1 s delay."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from platoonlab.config import Config, parse
from platoonlab.errors import ConfigError
from platoonlab.sumo import SumoOptions, simulate
from platoonlab.sumo.crossval import cross_validate_law, window
from platoonlab.sumo.plexe import check_expressible


def issue_doc(delay: float, duration: float = 40.0) -> dict[str, Any]:
    return {
        "platoon": {"vehicles": 6, "topology": "pf"},
        "vehicle": {"tau": 0.6, "length": 4.0},
        "spacing": {"headway": 1.0, "standstill": 2.0},
        "controller": {"kind": "ploeg", "kp": 0.25, "kd": 0.6, "delay_own_state": False},
        "comms": {"delay": delay},
        "leader": {
            "segments": [
                {"kind": "step", "start": 2.0, "end": 6.0, "value": 1.0},
                {"kind": "sine", "start": 10.0, "end": 35.0, "amplitude": 0.5, "omega": 1.0},
            ]
        },
        "sim": {"duration": duration, "dt": 0.01},
    }


def with_(doc: dict[str, Any], path: str, value: Any) -> Config:
    return parse(doc).replace({path: value})


@pytest.mark.slow
@pytest.mark.parametrize("delay", [0.0, 0.1])
def test_issue_scenario_agrees(delay: float) -> None:
    # With 0.1 s this was 0.22 m apart: ours took v_{i-1} from the delayed beacon, and the
    # plexe driver fed u_{i-1} undelayed. Now ~2e-7 m with and without the delay.
    agreement = cross_validate_law(parse(issue_doc(delay)))
    assert agreement.ok, str(agreement)
    assert agreement.max_diff["spacing_error"] < 1e-6
    assert agreement.peak["spacing_error"] > 1e-3


def test_the_delay_is_fed_to_plexe() -> None:
    # Plexe's PLOEG with u_{i-1} 0.2 s late differs from the undelayed one, and matches
    # ours with the same delay.
    cfg0 = parse(issue_doc(0.0, duration=8.0))
    cfg1 = parse(issue_doc(0.2, duration=8.0))
    plexe0 = simulate(cfg0, SumoOptions(driver="plexe"))
    plexe1 = simulate(cfg1, SumoOptions(driver="plexe"))
    ours1 = simulate(cfg1, SumoOptions(driver="platoonlab"))
    assert np.max(np.abs(plexe0.spacing_error[:, 1:] - plexe1.spacing_error[:, 1:])) > 1e-3
    assert np.max(np.abs(ours1.spacing_error[:, 1:] - plexe1.spacing_error[:, 1:])) < 1e-5


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        ("comms.loss", 0.1, r"^comms\.loss: Plexe's controllers get"),
        ("comms.rate", 10.0, r"^comms\.rate: "),
        ("comms.delay", 0.015, r"^comms\.delay: must be a multiple of sim\.dt"),
        ("comms.timeout", 0.05, r"^comms\.timeout: Plexe has no fallback"),
        ("controller.delay_own_state", True, r"^controller\.delay_own_state: "),
        ("sensors.gap_noise", 0.1, r"^sensors\.gap_noise: Plexe's laws read SUMO's true"),
        ("lowlevel.jerk_limit", 5.0, r"^lowlevel\.jerk_limit: "),
        ("controller.rate", 10.0, r"^controller\.rate: "),
        ("platoon.topology", "bd", None),  # BD holds the predecessor: expressible
        ("spacing.standstill", 3.0, r"^spacing\.standstill: Plexe's ploeg uses 2 m, got 3"),
    ],
)
def test_what_plexe_cannot_run_is_named(path: str, value: Any, message: str | None) -> None:
    doc = issue_doc(0.1, duration=1.0)
    cfg = with_(doc, path, value)
    if message is None:
        check_expressible(cfg)
        return
    with pytest.raises(ConfigError, match=message) as err:
        check_expressible(cfg)
    assert "\n" not in str(err.value)


def test_ploeg_needs_the_predecessor() -> None:
    doc = issue_doc(0.0, duration=1.0)
    doc["platoon"] = {"vehicles": 4, "neighbors": {"1": [0], "2": [0], "3": [0]}}
    pattern = r"^platoon\.neighbors: .*\(vehicle 2 does not receive vehicle 1\)"
    with pytest.raises(ConfigError, match=pattern):
        check_expressible(parse(doc))


def test_window_ends_at_the_first_stop() -> None:
    doc = issue_doc(0.0, duration=14.0)
    doc["leader"] = {
        "segments": [
            {"kind": "step", "start": 1.0, "end": 3.0, "value": 1.0},
            {"kind": "brake-to-stop", "start": 5.0, "value": -2.0},
        ]
    }
    res = simulate(parse(doc), SumoOptions(driver="plexe"))
    m = window(res)
    assert res.v[m - 1, 0] > 0.0  # the leader stops first
    assert res.v[m, 0] == 0.0
    assert np.all(res.v[m - 1] > 0.0)
    assert window(res, res) == m
