"""A controller from outside the package, and the linearisation hook that lets ``analyze``
and ``map`` cover it (:mod:`platoonlab.control.linearization`).

Tolerances: two linearisations of the same linear law give the same polynomial loop to
1e-12 and the same exact verdicts to 1e-9 (relative; rounding only). The derivative check
uses central differences of step 1e-3 on a linear law: exact up to rounding, 1e-8. Time
domain against the analysis: steady-state amplitude ratios a_i/a_0 of a sinusoidal leader
against |P_i/P_0(jω)| within 2 %, as ``tests/sim/test_sim_frequency.py`` holds the paper's
law (the engine samples at dt = 0.01 s and Ploeg's state is integrated by forward Euler).
"""

from __future__ import annotations

import copy
import itertools
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from cli_contract import EXAMPLES, assert_one_line_error, example, run_in_process, write_config

from platoonlab.analysis import analyze
from platoonlab.analysis.interconnection import build, frequency_response
from platoonlab.config import Config, load_config, parse
from platoonlab.control.linearization import SIGNALS
from platoonlab.sim import simulate

CUSTOM = EXAMPLES / "custom_controller.toml"
MY_CONTROLLER = f"{EXAMPLES}/my_controller.py:MyController"


def paper_with(controller: dict[str, Any], **platoon: Any) -> dict[str, Any]:
    doc = example("paper_tpf.toml")
    doc["controller"] = controller
    merged = {**doc["platoon"], **platoon}  # type: ignore[dict-item]
    doc["platoon"] = {k: v for k, v in merged.items() if v is not None}  # None: drop the key
    return doc


def toy(toys: Path, name: str = "ErrorForm") -> str:
    return f"{toys}/error_form.py:{name}"


PAPER_GAINS = {"kp": 0.1, "kv": 0.61, "ka": 0.41}
VARIANTS = {
    "paper": {},
    "own-undelayed-r3": {"controller.delay_own_state": False, "platoon.predecessors": 3},
    "heterogeneous": {"vehicles": [{"index": 2, "tau": 0.5, "kp": 0.2}, {"index": 3, "h": 1.1}]},
}


def variant(doc: dict[str, Any], name: str, tmp_path: Path) -> Config:
    doc = copy.deepcopy(doc)
    doc["platoon"]["vehicles"] = 5
    for path, value in VARIANTS[name].items():
        if path == "vehicles":
            doc["vehicles"] = [
                {("headway" if k == "h" else k): x for k, x in ov.items()} for ov in value
            ]
        else:
            table, key = path.split(".")
            doc[table][key] = value
    return load_config(write_config(tmp_path, doc, name=f"{name}.toml"))


@pytest.mark.parametrize("name", sorted(VARIANTS))
def test_a_linear_law_written_differently_agrees_with_the_linear_analysis(
    tmp_path: Path, toys: Path, name: str
) -> None:
    linear = variant(paper_with({"kind": "linear", **PAPER_GAINS}), name, tmp_path)
    (tmp_path / "toy").mkdir()
    other = variant(paper_with({"kind": toy(toys), **PAPER_GAINS}), name, tmp_path / "toy")
    ic_lin, ic_toy = build(linear), build(other)
    for part in ("a", "b", "a0", "b0"):
        np.testing.assert_allclose(getattr(ic_toy, part), getattr(ic_lin, part), atol=1e-12)

    rep_lin, rep_toy = analyze(linear), analyze(other)
    assert rep_toy.internally_stable == rep_lin.internally_stable
    assert rep_toy.delay_margin == pytest.approx(rep_lin.delay_margin, rel=1e-9)
    for v_lin, v_toy in zip(rep_lin.vehicles, rep_toy.vehicles, strict=True):
        assert v_toy.position_ratio.norm == pytest.approx(v_lin.position_ratio.norm, rel=1e-9)
        if v_lin.spacing_ratio is not None:
            assert v_toy.spacing_ratio is not None
            assert v_toy.spacing_ratio.norm == pytest.approx(v_lin.spacing_ratio.norm, rel=1e-9)
        assert v_toy.delay_margin == pytest.approx(v_lin.delay_margin, rel=1e-9)
    # The paper's closed forms are the linear law's only.
    assert any(v.hinf for v in rep_lin.vehicles)
    assert not any(v.hinf or v.conditions for v in rep_toy.vehicles)


def _view(config: Config, i: int, rng: np.random.Generator) -> dict[str, Any]:
    n = config.n
    return {
        "p": -np.arange(n) * 12.0 + rng.normal(0, 1, n),
        "v": 10.0 + rng.normal(0, 1, n),
        "a": rng.normal(0, 0.3, n),
        "u": rng.normal(0, 0.3, n),
        "gap": 11.0 + rng.normal(),
        "gap_rate": rng.normal(),
    }


def _law(config: Config, i: int, x: dict[str, Any]) -> float:
    cls = config.controller_cls
    veh = config.vehicles[i]
    nbrs = np.array(config.topology.neighbors[i], dtype=np.int64)
    known = np.zeros(config.n, dtype=np.bool_)
    known[list(nbrs)] = True
    known[i] = True
    arr = [np.array([getattr(w, f) for w in config.vehicles]) for f in ("headway", "standstill")]
    length = np.array([w.length for w in config.vehicles])
    params = np.asarray(cls.pack(veh.gains, veh, config), dtype=np.float64)
    mem = np.zeros(max(1, cls.memory))
    return float(
        cls.law(
            i, nbrs, x["p"], x["v"], x["a"], x["u"], known, x["gap"], x["gap_rate"],
            arr[0], arr[1], length, params, mem, 0.01,
        )
    )  # fmt: skip


STATIC_LAWS = {
    "linear-mpf": {"kind": "linear", **PAPER_GAINS},
    "linear-bdl": {"kind": "linear", **PAPER_GAINS},
    "acc": {"kind": "acc", "kp": 0.3, "kv": 0.9, "headway": 1.2},
    "my_controller": {"kind": MY_CONTROLLER, "kp": 0.2, "kd": 0.7, "kff": 0.5},
    "error-form": {"kind": "TOY", **PAPER_GAINS},
}
TOPOLOGY = {"linear-bdl": "bdl", "my_controller": "pf"}


@pytest.mark.parametrize("name", sorted(STATIC_LAWS))
def test_linearize_is_the_derivative_of_the_law(tmp_path: Path, toys: Path, name: str) -> None:
    controller = dict(STATIC_LAWS[name])
    if controller["kind"] == "TOY":
        controller["kind"] = toy(toys)
    doc = paper_with(controller)
    if name in TOPOLOGY:
        doc = paper_with(controller, topology=TOPOLOGY[name], predecessors=None)
    config = load_config(write_config(tmp_path, doc))
    rng = np.random.default_rng(7)
    step = 1e-3
    for i in range(1, config.n):
        lin = config.controller_cls.linearize(config.vehicles[i].gains, config.vehicles[i], config)
        assert lin.den == (1.0,)
        base = _view(config, i, rng)

        def derivative(key: str, j: int | None, base: dict[str, Any] = base, i: int = i) -> float:
            out = []
            for sign in (1.0, -1.0):
                x = copy.deepcopy(base)
                if j is None:
                    x[key] += sign * step
                else:
                    x[key][j] += sign * step
                out.append(_law(config, i, x))
            return (out[0] - out[1]) / (2 * step)

        for signal in SIGNALS:
            for j in range(config.n):
                coef = lin.signal(signal).get(j, ())
                assert derivative(signal, j) == pytest.approx(sum(coef), abs=1e-8), (signal, j)
        for key in ("gap", "gap_rate"):
            assert derivative(key, None) == pytest.approx(sum(getattr(lin, key)), abs=1e-8), key


CRUISE = 10.0  # m/s: nobody stops during the oscillation


def steady_amplitude(t: np.ndarray, x: np.ndarray, omega: float) -> float:
    """Amplitude of the ω component of x by least squares on sin, cos and a constant."""
    basis = np.column_stack([np.sin(omega * t), np.cos(omega * t), np.ones_like(t)])
    coef, *_ = np.linalg.lstsq(basis, x, rcond=None)
    return float(np.hypot(coef[0], coef[1]))


def sine_led(doc: dict[str, Any], omega: float, tmp_path: Path) -> Config:
    periods, settle = 6, 150.0
    doc = copy.deepcopy(doc)
    n = doc["platoon"]["vehicles"]
    doc["leader"] = {
        "segments": [{"kind": "sine", "start": 0.0, "amplitude": 0.05, "omega": omega}]
    }
    doc["sim"] = {
        "duration": float(np.ceil(settle + periods * 2 * np.pi / omega)),
        "dt": 0.01,
        "initial": {"speeds": [CRUISE] * n},
    }
    doc["vehicle"] = {**doc["vehicle"], "allow_reverse": True}
    return parse(doc, source=tmp_path / "sine.toml")


DYNAMIC = {
    "ploeg": {"kind": "ploeg", "kp": 0.2, "kd": 0.7},
    "my_controller": {"kind": MY_CONTROLLER, "kp": 0.2, "kd": 0.7, "kff": 0.5},
}


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("omega", [0.3, 1.0])
@pytest.mark.parametrize("name", sorted(DYNAMIC))
def test_simulated_amplitude_ratios_match_the_linearisation(
    tmp_path: Path, name: str, omega: float
) -> None:
    doc = paper_with(DYNAMIC[name], topology="pf", predecessors=None)
    cfg = sine_led(doc, omega, tmp_path)
    res = simulate(cfg)
    late = res.t >= res.t[-1] - 6 * 2 * np.pi / omega
    amps = np.array([steady_amplitude(res.t[late], res.a[late, i], omega) for i in range(cfg.n)])
    exact = np.abs(frequency_response(cfg, [omega]).positions[0])
    np.testing.assert_allclose(amps[1:] / amps[0], exact, rtol=0.02)


def _peak(res: Any, i: int, start: float, end: float) -> float:
    on = (res.t >= start) & (res.t < end)
    return float(np.max(np.abs(res.spacing_error[on, i])))


@pytest.mark.timeout(600)
def test_the_custom_examples_verdict_is_what_the_simulation_does(tmp_path: Path) -> None:
    # analyze: internally stable below a delay margin of ~0.91 s, spacing errors not
    # amplified (||E_i/E_(i-1)||∞ = 1 only in the limit ω -> 0).
    config = load_config(CUSTOM)
    rep = analyze(config)
    assert rep.internally_stable
    assert 0.85 < rep.delay_margin < 1.0
    assert rep.string_stable
    res = simulate(config)
    assert not res.collisions
    peaks = [float(np.max(np.abs(res.spacing_error[:, i]))) for i in range(1, config.n)]
    # Not amplified along the string: each follower's peak at most its predecessor's
    # (2 % for the sampled loop; the exact ratio is <= 1).
    for ahead, behind in itertools.pairwise(peaks):
        assert behind <= 1.02 * ahead
    # Beyond the margin the analysis says unstable: the simulated error grows.
    doc = example("custom_controller.toml")
    doc["controller"]["kind"] = MY_CONTROLLER  # type: ignore[index]
    doc["comms"] = {"delay": 1.2}
    unstable = load_config(write_config(tmp_path, doc))
    assert not analyze(unstable).internally_stable
    res_u = simulate(unstable)
    assert res_u.collisions or _peak(res_u, config.n - 1, 50.0, 60.0) > 10 * max(peaks)


def test_analyze_and_map_take_the_custom_example(tmp_path: Path) -> None:
    run = run_in_process(["analyze", CUSTOM])
    assert run.code == 0, run.describe()
    assert "analysed exactly through its linearisation" in run.stdout
    out = tmp_path / "map.png"
    run = run_in_process(
        ["map", CUSTOM, "--x", "controller.kp=0.1:0.4:3", "--y", "comms.delay=0:1.2:3", "-o", out]
    )
    assert run.code == 0, run.describe()
    assert out.is_file()
    data = json.loads(out.with_suffix(".json").read_text(encoding="utf-8"))
    assert data["criterion"] == "error"  # no H_l: the exact spacing-error criterion
    stable = np.array(data["internally_stable"])  # rows: delay 0, 0.6, 1.2 s
    assert stable[0].all()
    assert not stable[2, 1:].any()  # beyond the margin (0.91 s at kp = 0.2)
    assert all(m is not None and m >= -1e-9 for m in data["string_margin"][0])


@pytest.mark.timeout(300)
def test_a_controller_without_linearization(tmp_path: Path, toys: Path) -> None:
    path = write_config(tmp_path, paper_with({"kind": toy(toys, "Opaque"), **PAPER_GAINS}))
    assert run_in_process(["check", path]).code == 0
    run = run_in_process(["simulate", path, "-o", tmp_path / "out", "--no-plots"])
    assert run.code == 0, run.describe()
    for args in (
        ["analyze", path],
        [
            "map",
            path,
            "--x",
            "controller.kp=0.1:0.2:2",
            "--y",
            "controller.kv=0.5:0.6:2",
            "-o",
            tmp_path / "m.png",
        ],
    ):
        message = assert_one_line_error(run_in_process(args), "offers no linearisation")
        assert message.startswith("controller.kind: controller ")
