"""Our ploeg and acc laws against Plexe's PLOEG and ACC inside SUMO's CC model."""

from __future__ import annotations

import pytest

from platoonlab import simulate as native
from platoonlab.errors import ConfigError
from platoonlab.sumo import SumoOptions, simulate
from platoonlab.sumo.crossval import (
    LAW_ATOL,
    LAW_RTOL,
    PLANT_ATOL,
    PLANT_RTOL,
    compare,
    cross_validate_law,
    cross_validate_plant,
    law_agreement,
    plant_agreement,
    scenario,
)


@pytest.mark.parametrize("kind", ["ploeg", "acc"])
def test_our_law_equals_plexe(kind: str) -> None:
    # Ploeg et al. 2011 eq. (9) / Rajamani 2012 eq. 6.18, same discretisation on both
    # sides: agreement up to Plexe's 6-digit parameter strings (crossval module docstring).
    agreement = cross_validate_law(scenario(kind, vehicles=4, duration=20.0))
    assert agreement.ok, str(agreement)
    assert agreement.peak["spacing_error"] > 1e-3  # the scenario does excite the platoon


@pytest.mark.parametrize("kind", ["ploeg", "acc"])
def test_native_engine_equals_cosimulation(kind: str) -> None:
    agreement = cross_validate_plant(scenario(kind, vehicles=4, duration=20.0))
    assert agreement.ok, str(agreement)


def test_a_different_gain_is_caught() -> None:
    # The law comparison can fail: Plexe's PLOEG with kd = 0.7 against ours with kd = 0.5.
    cfg = scenario("ploeg", vehicles=3, duration=15.0)
    other = cfg.replace({"controller.kd": 0.5})
    agreement = compare(
        "kd", simulate(cfg, SumoOptions(driver="plexe")), simulate(other), LAW_RTOL, LAW_ATOL
    )
    assert not agreement.ok
    assert "DISAGREE" in str(agreement)


def test_plant_tolerance_catches_a_wrong_lag() -> None:
    # τ = 0.5 s against τ = 0.6 s in the native engine: beyond the plant tolerance.
    cfg = scenario("acc", vehicles=3, duration=15.0)
    agreement = compare(
        "tau", native(cfg), simulate(cfg.replace({"vehicle.tau": 0.6})), PLANT_RTOL, PLANT_ATOL,
        shift=0.01,
    )  # fmt: skip
    assert not agreement.ok


def test_plexe_needs_its_standstill_gap() -> None:
    cfg = scenario("ploeg", vehicles=3, duration=1.0).replace({"spacing.standstill": 1.0})
    with pytest.raises(ConfigError, match=r"spacing.standstill: Plexe's ploeg uses 2 m, got 1"):
        simulate(cfg, SumoOptions(driver="plexe"))


def test_plexe_acc_needs_kv_one_over_h() -> None:
    cfg = scenario("acc", vehicles=3, duration=1.0).replace({"controller.kv": 0.5})
    with pytest.raises(ConfigError, match=r"controller.kv: Plexe's ACC has kv = 1/h = 0.833333"):
        simulate(cfg, SumoOptions(driver="plexe"))


def test_plexe_runs_only_its_controllers() -> None:
    cfg = scenario("acc", vehicles=3, duration=1.0).replace(
        {"controller": {"kind": "linear", "kp": 0.1, "kv": 0.6, "ka": 0.4}}
    )
    with pytest.raises(
        ConfigError, match=r"controller\.kind: Plexe runs 'ploeg' or 'acc', got 'linear'"
    ):
        simulate(cfg, SumoOptions(driver="plexe"))


def test_the_full_tolerances_still_catch_a_wrong_gain_and_lag() -> None:
    # With the per-vehicle weights, time shifts and the standstill allowance: a 10 % lower
    # kd in Plexe, a 20 % longer lag in the native engine, on a 5-vehicle platoon from rest.
    cfg = scenario("ploeg", vehicles=5, duration=15.0).replace({"sim.initial.speeds": [0.0] * 5})
    ours = simulate(cfg)
    plexe_kd = simulate(cfg.replace({"controller.kd": 0.63}), SumoOptions(driver="plexe"))
    assert not law_agreement(cfg, plexe_kd, ours).ok
    assert law_agreement(cfg, simulate(cfg, SumoOptions(driver="plexe")), ours).ok
    slow = native(cfg.replace({"vehicle.tau": 0.6}))
    assert not plant_agreement(cfg, slow, ours).ok
    assert plant_agreement(cfg, native(cfg), ours).ok
