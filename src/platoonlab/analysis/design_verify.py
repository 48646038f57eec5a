"""The verification of a design by the full :func:`platoonlab.analysis.analyze` (general
interconnection, every vehicle) at the nominal scenario, the config's platoon size, the
largest and smallest of a robust size range (per-follower gains truncated to each), and the
worst case of the robust ranges."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from platoonlab.analysis.assess import analyze
from platoonlab.analysis.criteria import CriterionVerdict, StringCriterion, verdicts
from platoonlab.analysis.design_points import Point, Scenario, designed_config, finite
from platoonlab.analysis.design_problem import DesignProblem
from platoonlab.analysis.params import loop_params
from platoonlab.config import Config


@dataclass(frozen=True)
class Verification:
    """The full ``analyze`` of the designed config at one scenario."""

    scenario: Scenario
    internally_stable: bool
    delay_margin: float  # [s]
    verdicts: dict[StringCriterion, CriterionVerdict]
    holds: bool  # the requested criterion, stability and the delay-margin floor

    def to_dict(self) -> dict[str, Any]:
        return {
            "scenario": self.scenario.to_dict(),
            "internally_stable": self.internally_stable,
            "delay_margin": finite(self.delay_margin),
            "criteria": {c.value: v.to_dict() for c, v in self.verdicts.items()},
            "holds": self.holds,
        }


def verify(problem: DesignProblem, point: Point, scenario: Scenario) -> Verification:
    """Run the full :func:`analyze` (general interconnection, every vehicle) at ``scenario``."""
    cfg = designed_config(problem.config, point, scenario.vehicles).replace(
        {"vehicle.tau": scenario.tau, "comms.delay": scenario.delay}
    )
    rep = analyze(cfg, problem.criterion)
    vs = verdicts(rep)
    ok = bool(vs[problem.criterion].holds) and rep.internally_stable
    ok = ok and rep.delay_margin >= problem.min_delay_margin
    return Verification(scenario, rep.internally_stable, rep.delay_margin, vs, ok)


def original_gains(config: Config) -> tuple[float, float, float]:
    p = loop_params(config, config.n - 1)
    return p.kp, p.kv, p.ka


def verification_scenarios(problem: DesignProblem, worst: Scenario) -> list[Scenario]:
    p = loop_params(problem.config, problem.config.n - 1)
    sizes = {problem.config.n, problem.vehicles}
    rng = problem.range_of("vehicles")
    if rng is not None:  # the smallest platoon of the range too (a prefix of the largest)
        sizes.add(int(rng.lo))
    out = [Scenario(p.tau, p.delay, n) for n in sorted(sizes)]
    if (worst.tau, worst.delay) != (p.tau, p.delay):
        out.append(Scenario(worst.tau, worst.delay, problem.vehicles))
    return out
