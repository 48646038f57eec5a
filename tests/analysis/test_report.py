"""analyze(config): the paper's experiment, the JSON document, the text and the figure."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import platoonlab
from platoonlab.analysis import AnalysisReport, analyze
from platoonlab.analysis.interconnection import frequency_response
from platoonlab.analysis.margins import loop_stability
from platoonlab.config import Config
from platoonlab.plot import save

PAPER = {"tau": 0.9, "kp": 0.1, "kv": 0.61, "ka": 0.41, "h": 0.78, "delay": 0.05}


@pytest.fixture(scope="module")
def paper_cfg() -> Config:
    return platoonlab.load_config(Path(__file__).parents[2] / "examples" / "paper_tpf.toml")


@pytest.fixture(scope="module")
def report(paper_cfg: Config) -> AnalysisReport:
    return analyze(paper_cfg)


def test_paper_platoon_level_values(report: AnalysisReport) -> None:
    # h_min = 0.719 (section "Results"; eq. hmin_criteria with table two_pf_parameters).
    assert report.h_min == pytest.approx(0.7197, abs=5e-5)
    # ||H_l||∞ <= 1/r for r = 2 (fig. two_pf_sim_string_stability), the sup is |H_l(0)|.
    assert [e.l for e in report.hinf] == [1, 2]
    assert all(e.holds and e.norm == pytest.approx(0.5) for e in report.hinf)
    # Exact internal stability: the platoon margin is the r = 2 loop's closed form.
    assert report.internally_stable
    r2 = float(loop_stability(r=2, **PAPER).delay_margin)
    assert report.delay_margin == pytest.approx(r2, rel=1e-7)
    # No stability switch within 10 s: stable exactly on [0, margin).
    assert report.stable_intervals == ((0.0, report.delay_margin),)


def test_paper_string_stability_exact_and_per_vehicle(
    report: AnalysisReport, paper_cfg: Config
) -> None:
    # Exact definition: internally stable and ||E_i/E_{i-1}||∞ <= 1 for i = 2, 3.
    ratios = [v.spacing_ratio for v in report.vehicles[1:]]
    assert all(r is not None and r.holds for r in ratios)
    assert report.string_stable
    # Reference for the norms: a brute-force 2e4-point grid of the exact response.
    w = np.geomspace(1e-4, 1e3, 20_001)
    brute = np.abs(frequency_response(paper_cfg, w).spacing_ratio).max(axis=0)
    got = [r.norm for r in ratios if r is not None]
    np.testing.assert_allclose(got, brute, rtol=1e-4)
    # The paper's specification, per vehicle with its own r_i: vehicle 1 has r_1 = 1 and
    # ||H_1||∞ = 1.0796 > 1, so the specification fails there although the exact
    # spacing-error criterion holds for the platoon.
    v1 = report.vehicles[0]
    assert v1.r == 1
    assert v1.specification_holds is False
    assert v1.hinf[0].norm == pytest.approx(1.07957, abs=1e-4)
    assert report.specification_holds is False
    # Theorem 2's condition 6 fails for r_1 = 1; for r_i = 2 every condition holds
    # (section "Results": "the string stability criteria are met" with r = 2).
    assert v1.sufficient_conditions_hold is False
    assert all(v.sufficient_conditions_hold for v in report.vehicles[1:])
    assert report.sufficient_conditions_hold is False


def test_json_document(report: AnalysisReport) -> None:
    doc = json.loads(json.dumps(report.to_dict(), allow_nan=False))
    for key in (
        "h_min",
        "string_stable",
        "internally_stable",
        "sufficient_conditions_hold",
        "hinf",
        "delay_margin",
        "vehicles",
        "conditions",
    ):
        assert key in doc
    assert set(doc["hinf"][0]) >= {"l", "norm", "omega"}
    assert [v["index"] for v in doc["vehicles"]] == [1, 2, 3]
    assert [v["r_i"] for v in doc["vehicles"]] == [1, 2, 2]
    for v in doc["vehicles"]:
        assert {"hinf", "string_stable", "internally_stable", "delay_margin"} <= set(v)
    assert doc["vehicles"][0]["string_stable"] is None  # no E_0
    assert all(set(c) >= {"name", "value", "holds"} for c in doc["conditions"])
    assert "sufficient" in doc["verdict_kinds"]["sufficient_conditions_hold"]
    assert doc["verdict_kinds"]["string_stable"].startswith("exact")


def test_text_report_says_which_verdict_is_which(report: AnalysisReport) -> None:
    text = str(report)
    assert "EXACT" in text
    assert "SUFFICIENT" in text
    assert "theorem2.6[l=1]" in text
    assert "veh 1 theorem2.6[l=1]" in text  # the verdict names the failing condition
    assert "1.0796" in text  # vehicle 1's ||H_1||∞
    assert "sufficient conditions" in text.lower()
    # The paper's case: the exact criterion holds while the specification fails (vehicle 1).
    assert any(n.startswith("Disagreement: the paper's specification fails") for n in report.notes)


def test_figure_draws_curves_and_bounds(report: AnalysisReport, tmp_path: Path) -> None:
    out = tmp_path / "deep" / "dir" / "fig.png"
    fig = report.plot()
    assert save(fig, out) == [out]
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(out.parent.iterdir()) == [out]  # no temp file left behind
    ax_h, ax_r = fig.axes[:2]
    assert "rad/s" in ax_h.get_xlabel()
    assert ax_h.get_xscale() == "log"
    ys_h = [tuple(line.get_ydata()) for line in ax_h.get_lines()]
    assert (0.5, 0.5) in ys_h  # the 1/r line
    assert (1.0, 1.0) in ys_h  # vehicle 1's 1/r_1 line
    assert len(ax_h.get_lines()) == 5  # r_1 = 1: |H_1|, 1/r_1; r_i = 2: |H_1|, |H_2|, 1/r
    ys_r = [tuple(line.get_ydata()) for line in ax_r.get_lines()]
    assert (1.0, 1.0) in ys_r
    labels = ax_r.get_legend_handles_labels()[1]
    assert any("E_2/E_1" in s for s in labels)
    assert "paper_tpf" in fig.get_suptitle()


def test_bidirectional_platoon_has_only_exact_verdicts(paper_cfg: Config) -> None:
    rep = analyze(paper_cfg.replace({"platoon.topology": "bd", "platoon.predecessors": None}))
    # Vehicles 1 and 2 also listen to the vehicle behind: Theorem 1/2 and H_l do not apply.
    assert rep.sufficient_conditions_hold is None
    assert all(not v.mpf and v.hinf == () and v.conditions == () for v in rep.vehicles[:-1])
    # The last vehicle only has a predecessor (r_3 = 1): the closed forms apply to it.
    last = rep.vehicles[-1]
    assert last.mpf
    assert last.r == 1
    assert rep.specification_holds == last.specification_holds
    assert isinstance(rep.internally_stable, bool)
    json.dumps(rep.to_dict(), allow_nan=False)


def test_undelayed_own_states_give_an_infinite_margin(paper_cfg: Config) -> None:
    rep = analyze(paper_cfg.replace({"controller.delay_own_state": False}))
    assert np.isinf(rep.delay_margin)
    assert rep.to_dict()["delay_margin"] is None  # JSON: null means infinite


def test_another_law_gets_the_exact_verdicts_only(paper_cfg: Config) -> None:
    # ACC offers its linearisation: exact verdicts, none of the paper's closed forms.
    data = paper_cfg.to_dict()
    data["controller"] = {"kind": "acc"}
    rep = analyze(platoonlab.parse(data))
    assert all(not v.mpf and not v.hinf and v.h_min is None for v in rep.vehicles)
    assert rep.sufficient_conditions_hold is None
    assert any("analysed exactly through its linearisation" in n for n in rep.notes)
    assert "not applicable: controller 'acc'" in rep.render()
