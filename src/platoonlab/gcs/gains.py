"""The GCS's check of run-time gains, before anything is signed or sent.

:func:`check_gains` bounds a ``SET_GAINS`` from the page or the Python API: every value
finite, inside the controller schema's bounds (``kp > 0``, ``kv >= 0``, ...) and below
:data:`GAIN_MAX`, and the whole platoon with the new gains internally stable by the exact
analysis (:func:`platoonlab.analysis.platoon_stability.stability` of the interconnection,
as ``platoonlab analyze`` reports it) at the configured delay. A refused change raises
:class:`~platoonlab.errors.ConfigError` with the reason. Each vehicle checks a change again
on its own before it uses it (:mod:`platoonlab.runtime.gains`).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pydantic import BaseModel, ValidationError

from platoonlab.analysis.interconnection import build
from platoonlab.analysis.platoon_stability import stability
from platoonlab.config import Config, format_validation
from platoonlab.errors import AnalysisError, ConfigError

GAIN_MAX = {"kp": 10.0, "kv": 10.0, "ka": 10.0}
"""Largest value of each gain the GCS sends at run time: kp [1/s^2], kv [1/s], ka [-].

Two orders of magnitude above the paper's experiment gains (kp 0.1-0.2, kv 0.61, ka 0.41,
table ``two_pf_parameters``, ``examples/paper_tpf.toml``); the lower bounds are the
controller schema's (:class:`~platoonlab.control.params.LinearGains`). A gain without an
entry cannot be changed at run time. (A ``[controller]`` table of run-time ranges in the
config would replace this one.)"""


def check_gains(
    config: Config, current: list[Any], gains: dict[str, Any], target: int = -1
) -> dict[int, BaseModel]:
    """The validated gains of every vehicle ``gains`` would change (``target`` -1: all).

    ``current`` holds each vehicle's gains now. In order, each refusal a
    :class:`ConfigError` naming the gain: a value that is not finite; a gain the controller
    does not have, or outside its schema's bounds; above :data:`GAIN_MAX` (or without an
    entry there); a platoon that the exact analysis finds not internally stable with the
    new gains at the configured delay Δ (or a law it does not cover).
    """
    if not gains:
        raise ConfigError("gains: give at least one gain")
    for name, value in gains.items():
        if isinstance(value, int | float) and not math.isfinite(value):
            raise ConfigError(f"controller.{name}: must be finite, got {value!r}")
    cls = config.controller_cls
    targets = range(config.n) if target == -1 else (target,)
    checked: dict[int, BaseModel] = {}
    for i in targets:
        try:
            checked[i] = cls.Params.model_validate({**current[i].model_dump(), **gains})
        except ValidationError as exc:
            raise format_validation(exc, "controller") from None
    sample = next(iter(checked.values()))
    for name in gains:
        top = GAIN_MAX.get(name)
        if top is None:
            raise ConfigError(f"controller.{name}: cannot be changed at run time")
        value = float(getattr(sample, name))
        if value > top:
            raise ConfigError(f"controller.{name}: must be <= {top:g} at run time, got {value:g}")
    _check_stable(config, current, checked, f"with {_listed(gains)} on {_who(target)}")
    return checked


def _listed(gains: dict[str, Any]) -> str:
    return ", ".join(f"{k} = {v:g}" for k, v in gains.items())


def _who(target: int) -> str:
    return "every vehicle" if target == -1 else f"vehicle {target}"


def _check_stable(
    config: Config, current: list[Any], checked: dict[int, BaseModel], change: str
) -> None:
    """Refuse gains with which the whole platoon is not internally stable (exact, at Δ)."""
    new = [checked.get(i, current[i]) for i in range(config.n)]
    vehicles = tuple(
        dataclasses.replace(v, gains=g) for v, g in zip(config.vehicles, new, strict=True)
    )
    try:
        verdict = stability(build(dataclasses.replace(config, vehicles=vehicles)))
    except AnalysisError as exc:
        raise ConfigError(
            f"gains: run-time changes need the exact stability analysis, which refuses: {exc}"
        ) from None
    if verdict.stable:
        return
    if verdict.root_at_origin:
        why = "a root at s = 0"
    else:
        why = f"{verdict.rhp} roots in the right half-plane"
    raise ConfigError(
        f"gains: {change} the platoon is not internally stable"
        f" (exact analysis at delay {config.delay:g} s: {why}); nothing sent"
    )
