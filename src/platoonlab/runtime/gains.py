"""Run-time gain changes (GCS ``SET_GAINS``), re-checked on the vehicle before use.

The ranges live here, in one place: a gain configured as ``g`` may be changed at run time
to a finite value in ``[-R, R]`` with ``R = max(GAIN_SPAN |g|, GAIN_FLOOR)``, and the
controller's own ``Params`` model (signs, required keys) must accept the merged gains.
Then, for a law that offers its linearisation (``linearize``: the built-in laws and any
user law that does, see the README's "Extending platoonlab"), the exact analysis
(:func:`platoonlab.analysis.platoon_stability.stability` of the platoon with the new gains,
at the config's delay) must find the platoon internally stable, as the GCS requires before
it sends them; a law without one is checked on ranges only, and says so.

The analysis covers the whole platoon: the vehicle's view (:class:`PlatoonGains`) holds
the configured gains and every change that it accepted itself; a change for all vehicles
(``target = -1``) is checked by each on the same knowledge, so all reach the same verdict.
A change sent to one other vehicle is checked by that vehicle only (the analysis takes
about 0.1 s of CPU; four vehicles on one host running it at once for nothing stalled their
loops), so a later check by another vehicle uses that vehicle's configured gains.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from pydantic import BaseModel, ValidationError

from platoonlab.config import Config, parse
from platoonlab.errors import PlatoonlabError

GAIN_SPAN = 10.0
"""A gain may change at run time to at most this multiple of its configured magnitude [-]."""
GAIN_FLOOR = 1.0
"""... or to this magnitude, whichever is larger (gains configured as 0) [SI of the gain]."""
MAX_GAINS_JSON = 4096
"""Largest ``gains_json`` looked at [characters]."""


class GainsRefusedError(PlatoonlabError, ValueError):
    """A run-time gain change that fails a check; the message says which and why."""


def gain_ranges(config: Config, index: int) -> dict[str, tuple[float, float]]:
    """``{gain: (lo, hi)}`` allowed at run time for vehicle ``index`` (module docstring)."""
    out = {}
    for name, value in config.vehicles[index].gains.model_dump().items():
        if isinstance(value, float | int) and not isinstance(value, bool):
            r = max(GAIN_SPAN * abs(float(value)), GAIN_FLOOR)
            out[name] = (-r, r)
    return out


def parse_update(text: str) -> dict[str, float]:
    """The ``gains_json`` of a SET_GAINS: an object of finite numbers."""
    if len(text) > MAX_GAINS_JSON:
        raise GainsRefusedError(f"gains_json: {len(text)} characters, over {MAX_GAINS_JSON}")
    try:
        doc = json.loads(text)
    except (ValueError, RecursionError) as exc:
        raise GainsRefusedError(f"gains_json: not JSON ({exc})") from None
    if not isinstance(doc, dict) or not doc:
        raise GainsRefusedError('gains_json: must be a non-empty object {"gain": number}')
    out = {}
    for name, value in doc.items():
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise GainsRefusedError(f"{name}: must be a number, got {value!r}")
        x = float(value)
        if not math.isfinite(x):
            raise GainsRefusedError(f"{name}: must be finite, got {x}")
        out[str(name)] = x
    return out


def check_ranges(config: Config, index: int, update: Mapping[str, float]) -> None:
    """:class:`GainsRefusedError` unless every gain of ``update`` is one of vehicle ``index``'s
    and within its run-time range."""
    ranges = gain_ranges(config, index)
    for name, x in update.items():
        if name not in ranges:
            raise GainsRefusedError(f"{name}: not a run-time gain (known: {', '.join(ranges)})")
        lo, hi = ranges[name]
        if not lo <= x <= hi:
            raise GainsRefusedError(f"{name}: {x:g} outside the run-time range [{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class Verdict:
    """An accepted change: the new gains per changed vehicle, and how it was checked."""

    gains: dict[int, BaseModel]
    analysed: bool
    note: str


class PlatoonGains:
    """The platoon's current gains as every vehicle reconstructs them (module docstring)."""

    def __init__(self, config: Config) -> None:
        self.config = config
        self.gains: list[BaseModel] = [v.gains for v in config.vehicles]

    def check(self, update: Mapping[str, float], targets: Iterable[int]) -> Verdict:
        """The gains ``update`` gives ``targets``, checked; :class:`GainsRefusedError` if not."""
        cfg = self.config
        params = cfg.controller_cls.Params
        new: dict[int, BaseModel] = {}
        for i in targets:
            check_ranges(cfg, i, update)
            try:
                new[i] = params.model_validate({**self.gains[i].model_dump(), **update})
            except ValidationError as exc:
                err = exc.errors(include_url=False)[0]
                where = ".".join(str(x) for x in err["loc"]) or "gains"
                raise GainsRefusedError(f"{where}: {err['msg']}") from None
        if getattr(cfg.controller_cls, "linearize", None) is None:
            why = f"ranges only: {cfg.controller.kind!r} offers no linearisation to analyse"
            return Verdict(new, False, why)
        stable, note = self._stable({**dict(enumerate(self.gains)), **new})
        if not stable:
            raise GainsRefusedError(f"the platoon would be internally unstable: {note}")
        return Verdict(new, True, note)

    def _stable(self, gains: Mapping[int, BaseModel]) -> tuple[bool, str]:
        # Imported here: the analysis is only needed when gains change.
        from platoonlab.analysis.interconnection import build
        from platoonlab.analysis.platoon_stability import stability

        doc = self.config.to_dict()
        doc["vehicles"] = [
            {**ov, **gains[int(ov["index"])].model_dump()} for ov in doc.get("vehicles", [])
        ]
        have = {int(ov["index"]) for ov in doc["vehicles"]}
        doc["vehicles"] += [
            {"index": i, **g.model_dump()} for i, g in gains.items() if i not in have
        ]
        try:
            s = stability(build(parse(doc, source=self.config.source)))
        except (PlatoonlabError, ValueError, ArithmeticError) as exc:
            return False, f"analysis failed ({exc})"
        return bool(s.stable), (
            f"exact analysis: {s.rhp} right-half-plane roots at delay"
            f" {self.config.delay:g} s, delay margin {s.delay_margin:.3g} s"
        )

    def apply(self, verdict: Verdict) -> None:
        """Remember accepted gains."""
        for i, g in verdict.gains.items():
            self.gains[i] = g


def describe(gains: BaseModel) -> dict[str, Any]:
    """The gains as a plain dict (events, logs)."""
    return gains.model_dump()
