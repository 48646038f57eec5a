"""A leader segment kind from outside the package: its schema and profile registered with
``scenario.segment(kind, Schema)``, named in the config as ``"file.py:kind"``."""

from __future__ import annotations

import importlib
from pathlib import Path

import numpy as np
import pytest
from cli_contract import assert_one_line_error, example, run_in_process, write_config

from platoonlab.config import load_config
from platoonlab.config.leader import SEGMENT_SCHEMAS
from platoonlab.scenario import leader_profile
from platoonlab.sim import simulate

CHIRP = {"start": 2.0, "end": 20.0, "amplitude": 0.1, "omega": 0.2, "rate": 0.05}


def chirp_doc(toys: Path, **fields: object) -> dict[str, object]:
    doc = example("paper_tpf.toml")
    seg = {"kind": f"{toys}/chirp_segment.py:chirp", **CHIRP, **fields}
    doc["leader"] = {"segments": [seg, {"kind": "step", "start": 25.0, "value": -0.05}]}
    doc["sim"] = {**doc["sim"], "duration": 30.0}  # type: ignore[dict-item]
    return doc


def expected_u0(t: np.ndarray) -> np.ndarray:
    x = t - CHIRP["start"]
    wave = CHIRP["amplitude"] * np.sin(CHIRP["omega"] * x + 0.5 * CHIRP["rate"] * x * x)
    chirp = np.where((t >= CHIRP["start"] - 1e-9) & (t < CHIRP["end"] - 1e-9), wave, 0.0)
    return chirp + np.where(t >= 25.0 - 1e-9, -0.05, 0.0)


def test_builtins_are_registered_with_their_schema() -> None:
    assert {"step", "ramp", "sine", "half-sine", "brake-to-stop", "trajectory"} <= set(
        SEGMENT_SCHEMAS
    )


@pytest.mark.timeout(300)
def test_a_user_segment_is_checked_and_simulated(tmp_path: Path, toys: Path) -> None:
    path = write_config(tmp_path, chirp_doc(toys))
    config = load_config(path)
    seg = config.leader.segments[0]
    assert seg.kind == f"{toys}/chirp_segment.py:chirp"  # kept as written
    assert type(seg).__name__ == "ChirpSegment"

    profile = leader_profile(config)
    np.testing.assert_allclose(profile.u, expected_u0(profile.t), rtol=0, atol=1e-12)
    # A config dumped and parsed again (sweeps, maps) names the same module.
    again = leader_profile(config.replace({"sim.duration": 30.0}))
    np.testing.assert_array_equal(again.u, profile.u)

    run = run_in_process(["check", path])
    assert run.code == 0, run.describe()
    assert "chirp" in run.stdout

    run = run_in_process(
        ["simulate", path, "-o", tmp_path / "out", "--no-plots", "--format", "csv"]
    )
    assert run.code == 0, run.describe()
    res = simulate(config)
    np.testing.assert_allclose(res.leader_command, expected_u0(res.t)[: res.t.size], atol=1e-12)


def test_a_second_import_registers_nothing_twice(tmp_path: Path, toys: Path) -> None:
    load_config(write_config(tmp_path, chirp_doc(toys)))
    schema = SEGMENT_SCHEMAS["chirp"]
    load_config(write_config(tmp_path, chirp_doc(toys), name="again.toml"))
    assert SEGMENT_SCHEMAS["chirp"] is schema
    assert importlib.import_module(schema.__module__) is not None


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"rate": 20.0}, "leader.segments[0].rate: must be <= 10, got 20.0"),
        ({"ratee": 0.1}, "leader.segments[0].ratee: unknown key"),
        ({"end": None}, "leader.segments[0].end: "),
        ({"kind": "stair"}, "leader.segments[0].kind: unknown segment kind 'stair' (known:"),
        ({"kind": "{toys}/chirp_segment.py:warble"}, "registers no segment kind 'warble'"),
        ({"kind": "{toys}/absent.py:chirp"}, "leader.segments[0].kind: file"),
    ],
    ids=["bound", "typo", "wrong-type", "unknown-kind", "not-registered", "no-file"],
)
def test_a_bad_segment_is_one_line(
    tmp_path: Path, toys: Path, fields: dict[str, object], message: str
) -> None:
    doc = chirp_doc(toys)
    seg = doc["leader"]["segments"][0]  # type: ignore[index]
    for key, value in fields.items():
        if value is None:
            seg[key] = "soon"
        else:
            seg[key] = value.format(toys=toys) if isinstance(value, str) else value
    run = run_in_process(["check", write_config(tmp_path, doc)])
    assert_one_line_error(run, message)


def test_unknown_kind_lists_a_registered_user_kind(tmp_path: Path, toys: Path) -> None:
    load_config(write_config(tmp_path, chirp_doc(toys)))  # registers "chirp"
    doc = chirp_doc(toys, kind="stair")
    run = run_in_process(["check", write_config(tmp_path, doc)])
    message = assert_one_line_error(run, "unknown segment kind 'stair'")
    assert "chirp" in message
