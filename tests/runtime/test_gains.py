"""Run-time gains on the vehicle: finite, within the ranges, internally stable by the exact
analysis, or refused with the reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab.config import load_config
from platoonlab.runtime.gains import (
    GAIN_SPAN,
    GainsRefusedError,
    PlatoonGains,
    gain_ranges,
    parse_update,
)


@pytest.fixture
def platoon(paper_path: Path) -> PlatoonGains:
    return PlatoonGains(load_config(paper_path))


def test_ranges_follow_the_configured_gains(paper_path: Path) -> None:
    ranges = gain_ranges(load_config(paper_path), 1)
    # table two_pf_parameters: kp = 0.1, kv = 0.61, ka = 0.41
    assert ranges["kv"] == pytest.approx((-0.61 * GAIN_SPAN, 0.61 * GAIN_SPAN))
    assert ranges["kp"] == (-1.0, 1.0)  # the floor


@pytest.mark.parametrize(
    ("text", "why"),
    [
        ('{"ka": Infinity}', "finite"),
        ('{"kp": NaN}', "finite"),
        ('{"kp": -Infinity}', "finite"),
        ('{"kp": 1e400}', "finite"),
        ('{"kp": "0.1"}', "number"),
        ('{"kp": true}', "number"),
        ("[0.1]", "object"),
        ("{", "not JSON"),
        ("[" * 100_000 + "]" * 100_000, "characters"),
    ],
)
def test_non_numbers_are_refused_before_any_check(text: str, why: str) -> None:
    with pytest.raises(GainsRefusedError, match=why):
        parse_update(text)


@pytest.mark.parametrize(
    ("update", "why"),
    [
        ({"kp": 1e300}, "outside the run-time range"),
        ({"zz": 1.0}, "not a run-time gain"),
        ({"kp": -0.1}, "greater than 0"),
        ({"kp": 0.9, "kv": 0.0, "ka": 0.0}, "internally unstable"),
    ],
)
def test_bad_gains_are_refused_with_the_reason(
    platoon: PlatoonGains, update: dict[str, float], why: str
) -> None:
    with pytest.raises(GainsRefusedError, match=why):
        platoon.check(update, [1, 2, 3])


def test_stable_gains_are_accepted_and_remembered(platoon: PlatoonGains) -> None:
    verdict = platoon.check({"kp": 0.2}, [2])
    assert verdict.analysed
    assert "0 right-half-plane roots" in verdict.note
    platoon.apply(verdict)
    assert platoon.gains[2].model_dump()["kp"] == 0.2
    assert platoon.gains[1].model_dump()["kp"] == 0.1


def test_a_linearised_law_other_than_the_papers_is_checked_exactly(paper_path: Path) -> None:
    # Ploeg offers its linearisation: its run-time gains get the exact analysis on the
    # vehicle too (as on the GCS), and a destabilising kp is refused with the analysis.
    cfg = load_config(paper_path).replace({"controller": {"kind": "ploeg", "kp": 0.2, "kd": 0.7}})
    verdict = PlatoonGains(cfg).check({"kp": 0.3}, [1])
    assert verdict.analysed
    assert verdict.note.startswith("exact analysis:")
    with pytest.raises(GainsRefusedError, match="internally unstable: exact analysis: 6 right"):
        PlatoonGains(cfg).check({"kp": 1.0, "kd": 0.0}, [1, 2, 3])
