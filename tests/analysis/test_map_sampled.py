"""Rate and loss axes of ``platoonlab map`` (platoonlab.analysis.map_sampled).

Source of every reference: ``analyze``'s own sampled and mean-square verdicts
(platoonlab.analysis.sampled.sampled, platoonlab.analysis.mean_square.mean_square) of the
config at the point, on the paper's platform made linear (tests/analysis/sampled_cases.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from sampled_cases import platform
from test_mean_square import bd

from platoonlab.analysis.maps import check_grid, parse_axis, stability_map
from platoonlab.analysis.mean_square import mean_square
from platoonlab.analysis.sampled import sampled
from platoonlab.errors import ConfigError


# BD at gains x 19.2 (test_mean_square.py): at 2 Hz beacons loss crosses the mean-square
# boundary (q* = 0.09), so the grid holds both verdicts; 2 and 4 Hz keep the hyperperiod at
# 0.5 s (5 and 10 base steps), the 3 points of the check take ~1/3 of the map's time each.
@pytest.mark.slow
def test_map_verdicts_equal_analyze_at_random_points() -> None:
    cfg = bd(0.0)
    x = parse_axis("comms.rate=2:4:2", "--x")
    y = parse_axis("comms.loss=0:0.3:2", "--y")
    assert check_grid(cfg, x, y) == "sampled"
    smap = stability_map(cfg, x, y)
    assert smap.ms_stable is not None
    assert smap.ms_string_stable is not None
    rng = np.random.default_rng(16)
    picked = rng.choice(4, size=3, replace=False)
    for iy, ix in (divmod(int(k), 2) for k in picked):
        point = cfg.replace({"comms.rate": float(x.values[ix]), "comms.loss": float(y.values[iy])})
        s = sampled(point)
        ms = mean_square(point)
        where = (float(x.values[ix]), float(y.values[iy]))
        assert smap.internally_stable[iy, ix] == s.internally_stable, where
        assert smap.string_stable[iy, ix] == s.string_stable, where
        assert smap.ms_stable[iy, ix] == ms.stable, where
        assert smap.ms_string_stable[iy, ix] == bool(ms.string_stable), where
    assert smap.ms_stable.any()  # both sides of the boundary on the map
    assert not smap.ms_stable.all()
    data = smap.to_dict()
    assert {"spectral_radius", "ms_stable", "ms_string_stable", "definitions"} <= set(data)
    smap.plot()


def test_a_grid_over_the_cap_is_refused_with_the_limit() -> None:
    cfg = platform()
    x = parse_axis("comms.rate=2:50:49", "--x")
    y = parse_axis("comms.loss=0:0.5:51", "--y")
    with pytest.raises(ConfigError, match=r"estimated at \d+ minutes"):
        check_grid(cfg, x, y)


def test_paper_criterion_is_refused_on_a_sampled_map() -> None:
    from platoonlab.analysis.criteria import StringCriterion

    x = parse_axis("comms.rate=5:10:2", "--x")
    y = parse_axis("controller.kp=0.1:0.2:2", "--y")
    with pytest.raises(ConfigError, match="sampled criteria"):
        stability_map(platform(), x, y, criterion=StringCriterion.PAPER)
