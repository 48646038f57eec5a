"""The engines reproduce the golden trajectories recorded before the step pipeline was
shared (issue 14: "no behaviour change"), to the last bit; see tests/golden/cases.py."""

from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest
from cases import CASES, FIELDS, path, run, sumo_version

SUMO_MISSING = "SUMO is not installed: pip install 'platoonlab[sumo]'"


def _needs_sumo(name: str) -> None:
    if CASES[name]().sim.engine != "sumo":
        return
    if all(importlib.util.find_spec(m) is not None for m in ("libsumo", "sumo")):
        return
    if os.environ.get("CI") == "true":
        pytest.fail(f"CI=true requires the SUMO extra; {SUMO_MISSING}")
    pytest.skip(SUMO_MISSING)


@pytest.mark.parametrize("name", list(CASES))
def test_the_engine_reproduces_its_golden_trajectories_bit_for_bit(name: str) -> None:
    _needs_sumo(name)
    golden = np.load(path(name))
    if "sumo_version" in golden and str(golden["sumo_version"]) != sumo_version():
        pytest.skip(
            f"{name} was recorded with SUMO {golden['sumo_version']}, this is {sumo_version()}:"
            " re-record it (tests/golden/cases.py --record) before trusting a difference"
        )
    now = run(name)
    for field in FIELDS:
        old, new = golden[field], now[field]
        assert old.shape == new.shape, (name, field, old.shape, new.shape)
        same = old == new
        if old.dtype.kind == "f":
            same |= np.isnan(old) & np.isnan(new)
        if not same.all():
            k, i = np.argwhere(~same)[0] if old.ndim == 2 else (np.argwhere(~same)[0][0], 0)
            diff = np.nanmax(np.abs(old.astype(float) - new.astype(float)))
            pytest.fail(
                f"{name}.{field}: {int((~same).sum())} samples differ, first at sample {k}"
                f" vehicle {i} ({old[k] if old.ndim == 1 else old[k, i]} ->"
                f" {new[k] if new.ndim == 1 else new[k, i]}), max |diff| {diff:.3g}"
            )
