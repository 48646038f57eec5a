"""The discrete-time (lifted) robust-delay test (platoonlab.analysis.robust_delay_lifted).

Sources: the lifted loop is platoonlab.analysis.sampled_model's (exact for the simulator);
the stability verdicts are :func:`platoonlab.sim.simulate` runs judged as in
tests/analysis/test_robust_delay_sim.py (same cases, patterns and criterion).
"""

from __future__ import annotations

from typing import Any

import pytest
from test_robust_delay_sim import GROWTH_MAX, TOY, case, growth, patterns

from platoonlab.analysis.robust_delay import robust_delay
from platoonlab.analysis.robust_delay_lifted import lifted_loop, lifted_verdict
from platoonlab.errors import AnalysisError
from platoonlab.sim import simulate

pytestmark = pytest.mark.slow

PLATFORM: dict[str, Any] = {"topology": "bd", "beacons": 10.0, "control": (10.0, 50.0)}


def test_jitter_that_cannot_change_the_packet_read_is_exact() -> None:
    """10 Hz beacons read by a 10 Hz controller on the same ticks: a total delay in
    [0.05, 0.1] s always delivers the packet of the tick before (by hand: it arrives 3-5
    base steps of 0.02 s after its tick, before the next tick 5 steps later), so W = 0 and
    γ = 0: the lifted test certifies whatever the links' loop gain."""
    v = lifted_verdict(case(**PLATFORM, jitter={"dist": "uniform", "max": 0.05}))
    assert v.certified
    assert v.gain == 0.0
    # a timeout the ages reach (up to 0.18 s here) would run the fallback: not certified
    cfg = case(**PLATFORM, jitter={"dist": "uniform", "max": 0.05})
    assert not lifted_verdict(cfg.replace({"comms.timeout": 0.15})).certified
    assert lifted_verdict(cfg.replace({"comms.timeout": 0.5})).certified
    # one more step of delay crosses the next tick: the read packet can change
    loop = lifted_loop(case(**PLATFORM, jitter={"dist": "uniform", "max": 0.06}))
    assert loop.gammas((0.11,) * len(loop.links)).max() > 0.0


def test_no_jitter_between_followers_is_a_reason() -> None:
    with pytest.raises(AnalysisError, match="no jitter on a link between followers"):
        lifted_loop(case(**PLATFORM))


@pytest.mark.parametrize(
    ("kw", "extra"),
    [(PLATFORM, 0.2), ({"topology": "bd"}, 0.4), ({"topology": "bd", "beacons": 10.0}, 0.4)],
    ids=["platform", "every-step", "beacons"],
)
def test_lifted_certified_cases_stay_bounded(kw: dict[str, Any], extra: float) -> None:
    """Certified by the lifted test with the switching toy's interval Δ ± extra, so under
    every pattern of tests/analysis/test_robust_delay_sim.py R_3 / R_2 <= GROWTH_MAX."""
    worst = case(**kw, jitter={"dist": TOY, "extra": extra, "dwell": 1.0})
    assert lifted_verdict(worst).certified
    for name, jit in patterns(worst, extra).items():
        ratio = growth(simulate(case(**kw, jitter=jit)))
        assert ratio <= GROWTH_MAX, f"{name}: R3/R2 = {ratio:.3g}"


def test_the_report_block_carries_the_lifted_verdict() -> None:
    """A sampled config's robust_delay block gains ``lifted`` (JSON) and a fourth text line;
    a config without rates has neither; a sampled config without jitter between followers
    says why."""
    cfg = case(**PLATFORM, jitter={"dist": "uniform", "max": 0.2})
    rd = robust_delay(cfg, True, 0.829)
    assert rd.to_dict()["lifted"]["certified"] is True
    assert rd.summary()[-1].startswith("  discrete-time (lifted) test: certified")
    plain = robust_delay(case(topology="bd"), True, 0.829)
    assert "lifted" not in plain.to_dict()
    assert len(plain.summary()) == 3
    exact = robust_delay(case(**PLATFORM), True, 0.829).to_dict()["lifted"]
    assert exact == {
        "applies": False,
        "reason": "no jitter on a link between followers: the sampled loop is exact",
    }
