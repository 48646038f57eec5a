"""Stability maps: closed-form grid against the point-wise exact analysis, each criterion's
verdict against analyze's, and Theorem 2's sufficiency checked numerically."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.analysis.criteria import StringCriterion, verdict
from platoonlab.analysis.frequency import hinf_h_l
from platoonlab.analysis.maps import StabilityMap, parse_axis, stability_map
from platoonlab.analysis.margins import loop_stability
from platoonlab.errors import ConfigError
from platoonlab.plot import save


@pytest.fixture(scope="module")
def paper() -> platoonlab.Config:
    return platoonlab.load_config(Path(__file__).parents[2] / "examples" / "paper_tpf.toml")


@pytest.fixture(scope="module")
def kp_kv_map(paper: platoonlab.Config) -> object:
    return stability_map(
        paper,
        parse_axis("controller.kp=0.02:0.4:13"),
        parse_axis("controller.kv=0.1:1.5:11"),
        criterion=StringCriterion.PAPER,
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
        # The relative margin 1 - ||H_l||∞ / (1/r) of the paper's specification: exact where
        # some criterion holds (the screen let it through); elsewhere the screen's, an upper
        # bound (from a lower bound of the norm) close to it.
        got = float(smap.string_margin[iy, ix])  # type: ignore[attr-defined]
        exact = any(smap.holds(c)[iy, ix] for c in StringCriterion)  # type: ignore[attr-defined]
        if not np.isnan(got) and exact:
            assert got == pytest.approx(1 - 2 * worst, abs=1e-9)
        elif not np.isnan(got):
            assert 1 - 2 * worst - 1e-12 <= got <= 1 - 2 * worst + 0.02


def test_map_agrees_with_analyze_at_the_paper_point(paper: platoonlab.Config) -> None:
    smap = stability_map(
        paper,
        parse_axis("controller.kp=0.1:0.2:2"),
        parse_axis("controller.kv=0.61:0.71:2"),
        criterion=StringCriterion.PAPER,
    )
    report = platoonlab.analyze(paper).to_dict()
    norms = [e["norm"] for e in report["hinf"]]
    # Table two_pf_parameters: r = 2, bound 1/r = 0.5 (eq. string_stability_specification).
    assert smap.string_margin[0, 0] == pytest.approx(1 - max(norms) / 0.5, abs=1e-6)


def _pick(smap: StabilityMap, crit: StringCriterion, rng: np.random.Generator) -> list:
    """Up to three random grid points where ``crit`` holds and three where it fails."""
    holds = smap.holds(crit)
    out = []
    for cls in (True, False):
        idx = np.argwhere(holds == cls)
        out += [tuple(int(i) for i in idx[k]) for k in rng.permutation(len(idx))[:3]]
    return out


@pytest.mark.parametrize("r", [2, 1])
def test_each_criterion_verdict_equals_analyzes_at_random_points(
    paper: platoonlab.Config, r: int
) -> None:
    # map --criterion C shades where analyze's verdict under C holds: same definitions
    # (the whole platoon, vehicle 1 included), so every point must agree with analyze.
    config = paper.replace({"platoon.predecessors": r})
    x = parse_axis("controller.kv=0.2:1.6:8")
    y = parse_axis("spacing.headway=0.4:2.4:9", "--y")
    rng = np.random.default_rng(17 + r)
    reports: dict[tuple[int, int], platoonlab.AnalysisReport] = {}
    seen: dict[StringCriterion, set[bool]] = {c: set() for c in StringCriterion}
    for crit in StringCriterion:
        smap = stability_map(config, x, y, criterion=crit, every_vehicle=True)
        assert smap.criterion is crit
        assert smap.to_dict()["criterion"] == crit.value
        assert np.array_equal(smap.string_stable, smap.holds(crit))
        for iy, ix in _pick(smap, crit, rng):
            if (iy, ix) not in reports:
                point = {
                    "controller.kv": float(x.values[ix]),
                    "spacing.headway": float(y.values[iy]),
                }
                reports[iy, ix] = platoonlab.analyze(config.replace(point))
            expected = verdict(reports[iy, ix], crit)
            assert bool(smap.string_stable[iy, ix]) == bool(expected.holds), (crit, iy, ix)
            seen[crit].add(bool(expected.holds))
            if expected.holds:  # exact on both sides where it holds
                assert smap.string_margin[iy, ix] == pytest.approx(expected.margin, abs=1e-6)
    if r == 1:  # on PF every criterion holds somewhere and fails somewhere
        assert all(v == {True, False} for v in seen.values()), seen
    else:  # on TPF shared gains never meet position (vehicle 2: ||P_2/P_1||∞ > 1)
        assert seen[StringCriterion.POSITION] == {False}
        assert seen[StringCriterion.ERROR] == {True, False}


def test_sufficient_region_lies_inside_the_exact_one(kp_kv_map: object) -> None:
    # Theorems 1 and 2 are sufficient conditions: wherever they hold, the exact verdicts
    # must be stable (the paper's claim, checked numerically over the grid).
    smap = kp_kv_map
    suff = smap.sufficient  # type: ignore[attr-defined]
    assert suff.any()
    assert np.all(smap.string_stable[suff])  # type: ignore[attr-defined]


def test_headway_delay_map_and_h_min(paper: platoonlab.Config, tmp_path: Path) -> None:
    smap = stability_map(
        paper,
        parse_axis("comms.delay=0:0.3:16"),
        parse_axis("spacing.headway=0.2:1.6:15"),
        criterion=StringCriterion.PAPER,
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
            "--criterion",
            "paper",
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
    assert data["criterion"] == "paper"
    assert data["criterion_definition"].startswith("||H_l||∞ <= 1/r_i")
    assert set(data["margins"]) == {"error", "position", "paper", "all"}
    assert set(data["fraction_by_criterion"]) == set(data["margins"])
    assert "string stable under paper" in proc.stdout
    assert out.is_file()
    unknown = subprocess.run(
        [sys.executable, "-m", "platoonlab", "map", str(paper.source), "--x",
         "controller.kp=0.05:0.3:6", "--y", "controller.kv=0.3:1.0:5", "--criterion", "ploeg",
         "-o", str(tmp_path / "u.png")],
        capture_output=True, text=True, check=False,
    )  # fmt: skip
    assert unknown.returncode == 2
    assert unknown.stderr.strip() == (
        "platoonlab: --criterion: unknown criterion 'ploeg' (known: error, position, paper, all)"
    )
    assert not (tmp_path / "u.png").exists()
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
    for crit in StringCriterion:
        assert bool(smap.holds(crit)[1, 1]) == bool(verdict(point, crit).holds)
    # Theorems 1 and 2 cover predecessor following only: not applicable (None) here.
    assert report["sufficient_conditions_hold"] is None
    assert not smap.sufficient.any()
