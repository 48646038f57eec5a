"""Channel models from outside the package: a loss model and a jitter distribution, each
registered with its schema and compiled draw, named in the config as ``"file.py:name"``,
and drawn alike by the simulator and by the runtime's network emulation."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_contract import assert_one_line_error, example, run_in_process, write_config

from platoonlab.comms import models
from platoonlab.comms.channel import LinkChannel, LinkParams
from platoonlab.config import load_config
from platoonlab.runtime.netem import Netem
from platoonlab.sim import simulate


def outage_doc(toys: Path, **params: object) -> dict[str, object]:
    doc = example("paper_tpf.toml")
    comms = {**doc["comms"], "rate": 10.0, "timeout": 0.35}  # type: ignore[dict-item]
    comms["loss_model"] = f"{toys}/outage_loss.py:outage"
    comms["loss_params"] = {"start": 0.02, "length": 5, **params}
    doc["comms"] = comms
    doc["sim"] = {**doc["sim"], "duration": 20.0}  # type: ignore[dict-item]
    return doc


def test_builtins_are_registered_in_code_order() -> None:
    # The codes in a link's row are the registration order of platoonlab.comms.
    assert list(models.LOSS_MODELS)[:3] == ["bernoulli", "gilbert-elliott", "distance"]
    assert list(models.JITTER_MODELS)[:3] == ["uniform", "normal", "exponential"]
    assert [m.code for m in list(models.JITTER_MODELS.values())[:3]] == [1, 2, 3]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_user_loss_model_is_checked_simulated_and_emulated(tmp_path: Path, toys: Path) -> None:
    path = write_config(tmp_path, outage_doc(toys))
    config = load_config(path)
    assert config.comms.loss_model.endswith("outage_loss.py:outage")  # kept as written

    # Its draws lose bursts of exactly `length` packets, at the renewal rate.
    link = LinkChannel(LinkParams.of(config.comms, None), seed=0, link=1)
    lost = np.array([link.lost(k, 0.0) for k in range(40_000)])
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    bursts = np.nonzero(edges == -1)[0] - np.nonzero(edges == 1)[0]
    assert set(bursts.tolist()) <= {5, 10, 15}  # back-to-back outages merge
    rate = 5 * 0.02 / (1 + 4 * 0.02)  # long-run loss (toy's docstring)
    assert lost.mean() == pytest.approx(rate, rel=0.1)

    # The runtime's emulation of the link takes the same packets.
    em = Netem(LinkChannel(LinkParams.of(config.comms, None), seed=0, link=1))
    assert [not em.offer(0.0, k) for k in range(2000)] == lost[:2000].tolist()

    # The simulator: the 0.5 s outages of 10 Hz beacons (> timeout 0.35 s) trigger the
    # fallback; without loss the same platoon never falls back.
    res = simulate(config)
    assert len(res.fallback) > 0
    clean = simulate(config.replace({"comms.loss_model": "bernoulli", "comms.loss_params": None}))
    assert clean.fallback == []

    run = run_in_process(["check", path])
    assert run.code == 0, run.describe()
    assert "outage" in run.stdout


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_a_user_jitter_is_simulated(tmp_path: Path, toys: Path) -> None:
    doc = example("paper_tpf.toml")
    jit = {"dist": f"{toys}/two_point_jitter.py:two-point", "extra": 0.04}
    doc["comms"] = {**doc["comms"], "rate": 10.0, "jitter": jit}  # type: ignore[dict-item]
    doc["sim"] = {**doc["sim"], "duration": 10.0}  # type: ignore[dict-item]
    config = load_config(write_config(tmp_path, doc))
    link = LinkChannel(LinkParams.of(config.comms, None), seed=0, link=0)
    delays = np.array([link.delay(k) for k in range(4000)])
    assert set(np.round(delays, 12).tolist()) == {0.05, 0.09}
    assert np.mean(delays > 0.07) == pytest.approx(0.5, abs=0.05)
    res = simulate(config)
    fixed = simulate(config.replace({"comms.jitter": None}))
    assert np.isfinite(res.p).all()
    assert not np.array_equal(res.u, fixed.u)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"loss_params": {"start": 0.1, "length": 0}}, "comms.loss_params.length: must be >= 1"),
        ({"loss_params": {"start": 0.1, "length": 5, "lenght": 2}}, "comms.loss_params.lenght"),
        ({"loss_model": "outagee"}, "comms.loss_model: unknown model 'outagee' (known:"),
        ({"loss_model": "{toys}/outage_loss.py:burst"}, "registers no model 'burst'"),
        ({"loss_model": "distance"}, "comms.loss_params.start: unknown key"),
        ({"loss_model": "bernoulli"}, "comms.loss_params: loss model 'bernoulli' takes none"),
        ({"gilbert_elliott": {"p_gb": 0.1, "p_bg": 0.5}}, "comms.gilbert_elliott: not a parameter"),
        ({"loss_params": None}, "comms.loss_params: required when loss_model"),
    ],
    ids=["bound", "typo", "unknown", "not-registered", "wrong-table", "none", "other", "missing"],
)
def test_a_bad_channel_model_is_one_line(
    tmp_path: Path, toys: Path, change: dict[str, object], message: str
) -> None:
    doc = outage_doc(toys)
    comms = dict(doc["comms"])  # type: ignore[call-overload]
    for key, value in change.items():
        if value is None:
            comms.pop(key, None)
        else:
            comms[key] = value.format(toys=toys) if isinstance(value, str) else value
    doc["comms"] = comms
    run = run_in_process(["check", write_config(tmp_path, doc)])
    assert_one_line_error(run, message.format(toys=toys))
