"""Rate and loss axes of ``platoonlab map`` (platoonlab.analysis.map_sampled).

Source of every reference: ``analyze``'s own sampled and mean-square verdicts
(platoonlab.analysis.sampled.sampled, platoonlab.analysis.mean_square.mean_square) of the
config at the point, on the paper's platform made linear (tests/analysis/sampled_cases.py).
"""

from __future__ import annotations

import numpy as np
import pytest
from sampled_cases import platform

from platoonlab.analysis.maps import check_grid, parse_axis, stability_map
from platoonlab.analysis.mean_square import mean_square
from platoonlab.analysis.sampled import sampled
from platoonlab.errors import ConfigError


@pytest.mark.slow
def test_map_verdicts_equal_analyze_at_random_points() -> None:
    cfg = platform(topology="bd")
    x = parse_axis("comms.rate=2:20:3", "--x")
    y = parse_axis("comms.loss=0:0.4:2", "--y")
    assert check_grid(cfg, x, y) == "sampled"
    smap = stability_map(cfg, x, y)
    rng = np.random.default_rng(16)
    for iy, ix in [(int(rng.integers(2)), int(rng.integers(3))) for _ in range(2)]:
        point = cfg.replace({"comms.rate": float(x.values[ix]), "comms.loss": float(y.values[iy])})
        s = sampled(point)
        ms = mean_square(point)
        assert smap.internally_stable[iy, ix] == s.internally_stable
        assert smap.string_stable[iy, ix] == s.string_stable
        assert smap.ms_stable is not None
        assert smap.ms_string_stable is not None
        assert smap.ms_stable[iy, ix] == ms.stable
        assert smap.ms_string_stable[iy, ix] == ms.string_stable
    data = smap.to_dict()
    assert {"spectral_radius", "ms_stable", "ms_string_stable", "definitions"} <= set(data)
    smap.plot()


def test_a_grid_over_the_cap_is_refused_with_the_limit() -> None:
    cfg = platform()
    x = parse_axis("comms.rate=2:50:49", "--x")
    y = parse_axis("comms.loss=0:0.5:51", "--y")
    with pytest.raises(ConfigError, match=r"at most \d+ points"):
        check_grid(cfg, x, y)


def test_paper_criterion_is_refused_on_a_sampled_map() -> None:
    from platoonlab.analysis.criteria import StringCriterion

    x = parse_axis("comms.rate=5:10:2", "--x")
    y = parse_axis("controller.kp=0.1:0.2:2", "--y")
    with pytest.raises(ConfigError, match="sampled criteria"):
        stability_map(platform(), x, y, criterion=StringCriterion.PAPER)
