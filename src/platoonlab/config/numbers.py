"""Finite numbers everywhere: no ``inf`` or ``nan`` in any table, bounded gains.

TOML writes ``inf`` and ``nan``; pydantic's ``allow_inf_nan=False`` covers the
:class:`~platoonlab.config.base.Section` tables, and these walks cover the rest (a
controller's ``Params``, the ``[[vehicles]]`` overrides) with the dotted path of the value.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from typing import Any

from pydantic import BaseModel

from platoonlab import bounds as lim
from platoonlab.config.errors import key_text
from platoonlab.errors import ConfigError


def numbers_in(value: Any, path: str) -> Iterator[tuple[str, float]]:
    """Every number (bools excluded) in a document, with its dotted path."""
    if isinstance(value, bool):
        return
    if isinstance(value, int | float):
        yield path, value
    elif isinstance(value, Mapping):
        for key, item in value.items():
            name = key_text(str(key))
            yield from numbers_in(item, f"{path}.{name}" if path else name)
    elif isinstance(value, list | tuple):
        for k, item in enumerate(value):
            yield from numbers_in(item, f"{path}[{k}]")


def check_finite(data: Any, prefix: str = "") -> None:
    """Raise :class:`ConfigError` at the first ``inf`` or ``nan`` anywhere in ``data``.

    TOML writes them as ``inf`` and ``nan``; no field of a config means them, and one
    would reach the analysis or the engine as a silent NaN. This covers every table,
    including the controller's gains (any controller's ``Params``) and the ``[[vehicles]]``
    overrides, whose models are not :class:`Section`.
    """
    for path, x in numbers_in(data, prefix):
        if isinstance(x, float) and not math.isfinite(x):
            raise ConfigError(f"{path}: must be finite, got {x!r}")


def check_gain_magnitudes(gains: BaseModel, prefix: str) -> None:
    """Every number of a controller's parameters: finite, magnitude <= bounds.GAIN_MAX."""
    for name in type(gains).model_fields:
        for path, x in numbers_in(getattr(gains, name), f"{prefix}.{name}"):
            if not math.isfinite(x):
                raise ConfigError(f"{path}: must be finite, got {x!r}")
            if abs(x) > lim.GAIN_MAX:
                raise ConfigError(
                    f"{path}: must be within ±{lim.GAIN_MAX:g} (a controller parameter"
                    f" in SI units), got {x!r}"
                )
