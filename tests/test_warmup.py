"""python -m platoonlab.warmup compiles the very specialisations the commands use: after it,
simulating the examples adds no new machine code to any kernel."""

from __future__ import annotations

from pathlib import Path

import pytest

from platoonlab import load_config
from platoonlab.runtime.fusion import Estimate, Fusion, kf_step
from platoonlab.runtime.supervisor import Beacon, Supervisor
from platoonlab.sim import simulate
from platoonlab.sim.kernel import run_kernel, run_kernel_linear
from platoonlab.step.stages import command, neighbour_view
from platoonlab.warmup import DEFAULT, main, warm

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@pytest.mark.slow
def test_after_the_warm_up_the_examples_compile_nothing() -> None:
    lines: list[str] = []
    took = warm(DEFAULT, report=lines.append)
    assert set(took) == {"byte code", "matplotlib", "vehicle", *DEFAULT}
    assert len(lines) == len(took)
    compiled = {
        k: set(d.overloads) for k, d in (("linear", run_kernel_linear), ("any", run_kernel))
    }
    assert all(compiled.values())
    for name in ("paper_tpf.toml", "paper_experiment.toml", "custom_controller.toml"):
        simulate(load_config(EXAMPLES / name).replace({"sim.duration": 2.0}))
    assert set(run_kernel_linear.overloads) == compiled["linear"]
    assert set(run_kernel.overloads) == compiled["any"]
    # A vehicle process's fusion steps use the one specialisation the warm-up compiled.
    fused = set(kf_step.overloads)
    assert len(fused) == 1
    fusion = Fusion(speed_std=0.02, accel_std=0.05, gap_std=0.02)
    for k in range(3):
        fusion.step(0.02 * k, 0.0, 0.0, 0.0, 5.0)
    assert set(kf_step.overloads) == fused
    # ... and its control ticks the stages the warm-up compiled.
    views, commands = set(neighbour_view.overloads), set(command.overloads)
    assert len(views) == 1
    assert len(commands) == 1
    config = load_config(EXAMPLES / "paper_tpf.toml")
    own = Estimate(1.0, -1.0, 0.5, 0.0, 1.2, 0.1)
    beacon = Beacon(0.9, 0.0, 0.6, 0.1, 0.0)
    for i in (1, 2):
        node = Supervisor(config, i)
        node.decide(1.0, own, own, 0.0, {0: beacon, 1: beacon}, running=True, dt=0.1)
        node.decide(5.0, own, own, 0.0, {0: beacon, 1: beacon}, running=True, dt=0.1)
    assert set(neighbour_view.overloads) == views
    assert set(command.overloads) == commands


def test_unknown_kernel_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["--kernels", "nonsense"])
    assert exc.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
