"""One clock and one grid: offsets from range and travel, from two-way V2V, given; gaps."""

from __future__ import annotations

import numpy as np
import pytest
from synth_platoon import OFFSETS, platoon, record

from platoonlab.config import Config
from platoonlab.errors import ConfigError, InputError
from platoonlab.experiment.align import clock_offsets, estimate_offsets, resample
from platoonlab.experiment.tracks import LinkTrack, Recording, Series, VehicleTrack


@pytest.fixture(scope="module")
def clean(paper: Config):  # type: ignore[no-untyped-def]
    return platoon(paper, duration=30.0)


def test_offsets_from_range_and_speed_only(clean) -> None:  # type: ignore[no-untyped-def]
    # No positions recorded: the travel is the integral of the speed (module docstring),
    # whose noise integrates to a random walk (0.01 m/s white at 50 Hz over 30 s: ~8 mm),
    # so the offsets are good to about 10 ms instead of the 1 ms of recorded positions.
    rec, _ = record(clean, offsets=OFFSETS, noise={"v": 0.01, "gap": 0.02})
    no_p = Recording(
        tuple(
            VehicleTrack(t.index, {k: s for k, s in t.signals.items() if k != "p"})
            for t in rec.vehicles
        )
    )
    found = estimate_offsets(no_p)
    np.testing.assert_allclose(found.offsets, OFFSETS, atol=0.02)


def test_offsets_from_two_way_v2v_stamps_when_there_is_no_range(clean) -> None:  # type: ignore[no-untyped-def]
    links = ((0, 1), (1, 0), (1, 2), (2, 1), (2, 3), (3, 2))
    rec, _ = record(clean, links, offsets=OFFSETS, jitter=0.0)
    no_gap = Recording(
        tuple(
            VehicleTrack(t.index, {k: s for k, s in t.signals.items() if k != "gap"})
            for t in rec.vehicles
        ),
        rec.links,
    )
    found = estimate_offsets(no_gap)
    assert found.methods[1:] == ("v2v",) * 3
    # NTP: exact when the delay is the same both ways (here a constant 0.05 s).
    np.testing.assert_allclose(found.offsets, OFFSETS, atol=1e-9)


def test_no_evidence_means_offset_zero(clean) -> None:  # type: ignore[no-untyped-def]
    rec, _ = record(clean)
    bare = Recording(tuple(VehicleTrack(t.index, {"v": t.signals["v"]}) for t in rec.vehicles))
    found = estimate_offsets(bare)
    assert found.methods == ("reference", "none", "none", "none")
    np.testing.assert_array_equal(found.offsets, 0.0)


def test_given_offsets_must_have_one_value_per_vehicle(clean) -> None:  # type: ignore[no-untyped-def]
    rec, _ = record(clean)
    assert clock_offsets(rec, (0.0, 0.1, 0.2, 0.3)).methods == ("given",) * 4
    with pytest.raises(ConfigError, match=r"experiment\.clock_offsets: needs 4 values"):
        clock_offsets(rec, (0.0, 0.1))


def test_resample_holds_commands_and_marks_long_gaps_missing() -> None:
    t = np.arange(0.0, 10.0, 0.1)
    keep = (t < 4.0) | (t > 6.0)  # 2 s without messages
    v = Series.build(t[keep], t[keep])
    u = Series.build([0.0, 5.0], [1.0, 2.0])
    rec = Recording((VehicleTrack(0, {"v": v, "u": u}), VehicleTrack(1, {"v": Series.build(t, t)})))
    al = resample(rec, 20.0)
    before, after = t[keep][t[keep] < 5].max(), t[keep][t[keep] > 5].min()  # 3.9 s, 6.1 s
    inside = (al.t > before + 1e-6) & (al.t < after - 1e-6)
    assert np.isnan(al.v[inside, 0]).all()
    np.testing.assert_allclose(al.v[~inside, 0], al.t[~inside], atol=1e-12)
    # zero-order hold: 1 until the next command at 5 s, then 2 (not a linear ramp)
    np.testing.assert_array_equal(al.u[(al.t >= 0) & (al.t < 5.0), 0], 1.0)
    assert al.u[np.argmin(np.abs(al.t - 5.0)), 0] == 2.0
    # the acceleration was not recorded: derived from the speed, dv/dt = 1
    assert al.derived["a"] == [0, 1]
    np.testing.assert_allclose(al.a[20:60, 1], 1.0, atol=1e-9)


def test_records_that_do_not_overlap_say_so() -> None:
    a = Series.build([0.0, 1.0], [0.0, 0.0])
    b = Series.build([100.0, 101.0], [0.0, 0.0])
    rec = Recording((VehicleTrack(0, {"v": a}), VehicleTrack(1, {"v": b})), source="x.bag")
    with pytest.raises(InputError, match="do not overlap in time"):
        resample(rec, 50.0)


def test_link_stamps_move_with_both_clocks() -> None:
    ln = LinkTrack.build(0, 1, [1], [10.0], [10.5])
    rec = Recording((VehicleTrack(0), VehicleTrack(1)), {(0, 1): ln})
    moved = rec.shifted([0.1, 0.4]).links[(0, 1)]
    assert (moved.sent[0], moved.received[0]) == pytest.approx((9.9, 10.1))
