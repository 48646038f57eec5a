"""``platoonlab map`` with rate and loss axes (issue 16 item 4) on the paper's platform
(examples/paper_tpf_platform.toml): a small grid writes the figure and the JSON with the
sampled and mean-square verdicts; a grid over the time cap is refused before any work.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_contract import assert_one_line_error, example, files_under, run_in_process, write_config

PLATFORM = "paper_tpf_platform.toml"


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_small_rate_loss_map_writes_the_sampled_verdicts(tmp_path: Path) -> None:
    config = write_config(tmp_path, example(PLATFORM))
    out = tmp_path / "maps" / "map.png"
    run = run_in_process(
        ["map", config, "--x=comms.rate=5:10:2", "--y=comms.loss=0:0.5:2", "-o", out]
    )
    assert run.code == 0, run.describe()
    assert files_under(out.parent) == {Path("map.png"), Path("map.json")}
    data = json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))
    assert data["method"] == "sampled"
    assert data["x"]["values"] == [5.0, 10.0]
    # MPF: block-triangular, loss cannot destabilise it in mean square (rho_2 = max(rho^2, q))
    assert data["ms_stable"] == [[True, True], [True, True]]
    assert all(r < 1 for row in data["spectral_radius"] for r in row)
    assert "mean-square stable" in run.stdout
    assert "sufficient region" not in run.stdout


@pytest.mark.timeout(120)
def test_a_rate_loss_grid_over_the_cap_is_refused_before_any_work(tmp_path: Path) -> None:
    config = write_config(tmp_path, example(PLATFORM))
    out = tmp_path / "maps" / "map.png"
    run = run_in_process(
        ["map", config, "--x=comms.rate=2:50:49", "--y=comms.loss=0:0.5:51", "-o", out]
    )
    assert_one_line_error(run, "--x, --y:", "estimated")
    assert not out.parent.exists()
