"""Stability maps: closed-form grid against the point-wise exact analysis, and Theorem 2's
sufficiency checked numerically."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.analysis.frequency import hinf_h_l
from platoonlab.analysis.maps import parse_axis, stability_map
from platoonlab.analysis.margins import loop_stability
from platoonlab.errors import ConfigError
from platoonlab.plot import save


@pytest.fixture(scope="module")
def paper() -> platoonlab.Config:
    return platoonlab.load_config(Path(__file__).parents[2] / "examples" / "paper_tpf.toml")


@pytest.fixture(scope="module")
def kp_kv_map(paper: platoonlab.Config) -> object:
    return stability_map(
        paper, parse_axis("controller.kp=0.02:0.4:13"), parse_axis("controller.kv=0.1:1.5:11")
    )


def test_map_agrees_point_wise_with_the_scalar_analysis(
    paper: platoonlab.Config, kp_kv_map: object
) -> None:
    smap = kp_kv_map
    assert smap.method == "closed-form"  # type: ignore[attr-defined]
    assert smap.r == (2,)  # type: ignore[attr-defined]
    rng = np.random.default_rng(3)
    for _ in range(12):
        iy, ix = rng.integers(0, 11), rng.integers(0, 13)
        kp = smap.x.values[ix]  # type: ignore[attr-defined]
        kv = smap.y.values[iy]  # type: ignore[attr-defined]
        # Full-grid exact evaluation at the point, for the design r = 2 (paper's table).
        b = {"tau": 0.9, "kp": kp, "kv": kv, "ka": 0.41, "h": 0.78, "delay": 0.05}
        loop = loop_stability(**b, r=2)
        assert bool(smap.internally_stable[iy, ix]) == bool(loop.stable)  # type: ignore[attr-defined]
        worst = max(float(hinf_h_l(**b, r=2, l=k).norm) for k in (1, 2))
        assert smap.string_margin[iy, ix] == pytest.approx(0.5 - worst, abs=1e-9)  # type: ignore[attr-defined]


def test_map_agrees_with_analyze_at_the_paper_point(paper: platoonlab.Config) -> None:
    smap = stability_map(
        paper, parse_axis("controller.kp=0.1:0.2:2"), parse_axis("controller.kv=0.61:0.71:2")
    )
    report = platoonlab.analyze(paper).to_dict()
    norms = [e["norm"] for e in report["hinf"]]
    # Table two_pf_parameters: r = 2, bound 1/r = 0.5 (eq. string_stability_specification).
    assert smap.string_margin[0, 0] == pytest.approx(0.5 - max(norms), abs=1e-6)


def test_sufficient_region_lies_inside_the_exact_one(kp_kv_map: object) -> None:
    # Theorems 1 and 2 are sufficient conditions: wherever they hold, the exact verdicts
    # must be stable (the paper's claim, checked numerically over the grid).
    smap = kp_kv_map
    suff = smap.sufficient  # type: ignore[attr-defined]
    assert suff.any()
    assert np.all(smap.string_stable[suff])  # type: ignore[attr-defined]


def test_headway_delay_map_and_h_min(paper: platoonlab.Config, tmp_path: Path) -> None:
    smap = stability_map(
        paper, parse_axis("comms.delay=0:0.3:16"), parse_axis("spacing.headway=0.2:1.6:15")
    )
    curve = smap.h_min_curve()
    assert curve is not None
    delays, hmin = curve
    # eq. hmin_criteria with the table's values: 2 (0.9 + Δ) / (2·2·0.41 + 1).
    assert hmin == pytest.approx(2 * (0.9 + delays) / 2.64)
    # Below h_min no gain set is in Theorem 2's region.
    hh, dd = np.meshgrid(smap.y.values, smap.x.values, indexing="ij")
    assert not np.any(smap.sufficient & (hh < 2 * (0.9 + dd) / 2.64))
    out = tmp_path / "map.png"
    assert save(smap.plot(), out) == [out]
    assert out.stat().st_size > 10_000


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("controller.kp", "expected PATH=START:STOP:NUM"),
        ("controller.kz=0:1:5", "cannot map 'controller.kz'"),
        ("controller.kp=1:0:5", "START must be < STOP"),
        ("controller.kp=0:1:1", "NUM must be >= 2"),
    ],
)
def test_axis_errors(text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        parse_axis(text)


def test_cli_map(tmp_path: Path, paper: platoonlab.Config) -> None:
    out = tmp_path / "m.png"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "platoonlab",
            "map",
            str(paper.source),
            "--x",
            "controller.kp=0.05:0.3:6",
            "--y",
            "controller.kv=0.3:1.0:5",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    data = json.loads(out.with_suffix(".json").read_text())
    assert np.array(data["internally_stable"]).shape == (5, 6)
    assert out.is_file()
    bad = subprocess.run(
        [
            sys.executable,
            "-m",
            "platoonlab",
            "map",
            str(paper.source),
            "--x",
            "controller.kp=0.05:0.3:6",
            "--y",
            "controller.kp=0.3:1.0:5",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert bad.returncode == 2
    assert bad.stderr.strip() == "platoonlab: --y: must differ from --x, both are 'controller.kp'"


def test_other_topologies_are_mapped_point_by_point(paper: platoonlab.Config) -> None:
    # A bidirectional platoon has no closed form: each point is the whole interconnection.
    bd = paper.replace({"platoon.topology": "bd", "platoon.predecessors": None})
    smap = stability_map(
        bd, parse_axis("controller.kp=0.1:0.2:2"), parse_axis("spacing.headway=0.8:1.6:2")
    )
    assert smap.method == "interconnection"
    point = platoonlab.analyze(bd.replace({"controller.kp": 0.2, "spacing.headway": 1.6}))
    report = point.to_dict()
    assert bool(smap.internally_stable[1, 1]) == report["internally_stable"]
    # Theorems 1 and 2 cover predecessor following only: not applicable (None) here.
    assert report["sufficient_conditions_hold"] is None
    assert not smap.sufficient.any()
