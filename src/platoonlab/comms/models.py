"""The registries of channel models: loss models and jitter distributions.

A channel model is one module plus its registration. A **loss model** registers

- a name and the Section schema of its parameter table
  (:data:`platoonlab.config.comms.LOSS_SCHEMAS`; ``None`` for Bernoulli, whose one
  parameter is ``loss``);
- its packing: the parameter vector (at most :data:`LOSS_WIDTH` floats) of a link, by
  default the schema's fields in their declared order;
- one compiled draw of :data:`LOSS_SIGNATURE`,
  ``lost = draw(params, state, seed, link, counter, distance)``: is packet ``counter`` of
  ``link`` lost, given the sender–receiver ``distance`` [m] when it is sent? ``state`` is the
  link's own memory (:data:`LOSS_STATE` floats, zero at the start; a Markov state, a burst
  counter) and every random number comes from :mod:`platoonlab.comms.rng` keyed by the
  run's ``seed``, the ``link`` and the ``counter``, so a draw is a pure function of them and
  of the state.

A **jitter distribution** registers its schema (:data:`~platoonlab.config.comms.JITTER_SCHEMAS`),
its packing (at most :data:`JITTER_WIDTH` floats), a compiled draw of
:data:`JITTER_SIGNATURE`, ``extra = draw(params, seed, link, counter)`` [s] (the packet's
total delay is ``max(0, Δ + extra)``), and ``span(params)``: a quantile of the extra delay
that sizes the buffer of packets in flight.

The compiled engines take the draws as first-class functions (tuples of
:data:`MAX_MODELS` :class:`~platoonlab.jit.FunctionAddress`, :func:`loss_draws` and
:func:`jitter_draws`), so one machine-code kernel serves every model, a user's included,
cached on disk; the runtime's network emulation calls the same draws from Python
(:class:`platoonlab.comms.channel.LinkChannel`). A model of a user's module registers itself
the same way, and a config names it ``"file.py:name"``.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from numba import types

from platoonlab.config.base import Section
from platoonlab.config.comms import (
    JITTER_SCHEMAS,
    LOSS_SCHEMAS,
    JitterSection,
    LossParams,
    loss_table,
    register_schema,
)
from platoonlab.errors import ConfigError
from platoonlab.jit import FunctionAddress

LOSS_WIDTH = 6
"""Floats in a loss model's parameter vector."""
LOSS_STATE = 2
"""Floats of a link's loss-model state."""
JITTER_WIDTH = 2
"""Floats in a jitter distribution's parameter vector."""
MAX_MODELS = 8
"""Registered loss models (and jitter distributions) at most: the length of the tuples of
draws the engines are compiled for, fixed so that a new model does not recompile them."""

_f = types.float64
LOSS_SIGNATURE = types.boolean(_f[:], _f[:], types.uint64, types.int64, types.int64, _f)
"""``lost = draw(params, state, seed, link, counter, distance)``."""
JITTER_SIGNATURE = _f(_f[:], types.uint64, types.int64, types.int64)
"""``extra = draw(params, seed, link, counter)`` [s]."""

Pack = Callable[[Any], Sequence[float]]


@dataclass(frozen=True)
class LossModel:
    """A registered loss model (see the module docstring)."""

    name: str
    code: int  # its index in LOSS_MODELS: the row's loss_model column
    draw: Any  # @njit dispatcher compiled for LOSS_SIGNATURE
    pack: Pack  # LinkParams -> parameter vector


@dataclass(frozen=True)
class JitterModel:
    """A registered jitter distribution (see the module docstring)."""

    name: str
    code: int  # 1 + its index in JITTER_MODELS (0 in a row: no jitter)
    draw: Any  # @njit dispatcher compiled for JITTER_SIGNATURE
    pack: Pack  # its JitterSection -> parameter vector
    span: Callable[[Sequence[float]], float]  # parameter vector -> quantile of the extra [s]


LOSS_MODELS: dict[str, LossModel] = {}
"""Registry: loss model name -> :class:`LossModel`, in registration order."""
JITTER_MODELS: dict[str, JitterModel] = {}
"""Registry: jitter ``dist`` -> :class:`JitterModel`, in registration order."""


def fields_of(section: Section | None) -> tuple[float, ...]:
    """A table's fields as floats, in their declared order (the default packing)."""
    if section is None:
        return ()
    return tuple(float(getattr(section, name)) for name in type(section).model_fields)


def _table_pack(table: str) -> Pack:
    def pack(link: Any) -> Sequence[float]:
        return fields_of(getattr(link, table))

    return pack


def _check_width(what: str, name: str, width: int, limit: int) -> None:
    if width > limit:
        raise TypeError(f"{what} {name!r}: {width} parameters, at most {limit}")


def loss_model(
    name: str, schema: type[LossParams] | None = None, *, pack: Pack | None = None
) -> Callable[[Any], Any]:
    """Decorator registering the compiled ``draw`` of loss model ``name`` with the schema
    of its parameter table (and with it the config's validation). ``pack`` maps a link's
    :class:`~platoonlab.comms.channel.LinkParams` to the parameter vector; by default the
    table's fields in their declared order."""
    if schema is not None:
        _check_width("loss model", name, len(schema.model_fields), LOSS_WIDTH)

    def register(draw: Any) -> Any:
        if name not in LOSS_MODELS and len(LOSS_MODELS) >= MAX_MODELS:
            raise TypeError(f"loss model {name!r}: at most {MAX_MODELS} loss models")
        register_schema(LOSS_SCHEMAS, LossParams, "loss model", name, schema)
        code = list(LOSS_MODELS).index(name) if name in LOSS_MODELS else len(LOSS_MODELS)
        LOSS_MODELS[name] = LossModel(name, code, draw, pack or _table_pack(loss_table(name)))
        _loss_draws.cache_clear()
        return draw

    return register


def jitter_model(
    name: str,
    schema: type[JitterSection],
    *,
    span: Callable[[Sequence[float]], float],
    pack: Pack | None = None,
) -> Callable[[Any], Any]:
    """Decorator registering the compiled ``draw`` of jitter distribution ``name`` with its
    schema and ``span`` (a high quantile of the extra delay, from the parameter vector)."""
    params = [f for f in schema.model_fields if f != "dist"]
    _check_width("jitter", name, len(params), JITTER_WIDTH)

    def default_pack(jit: Any) -> Sequence[float]:
        return tuple(float(getattr(jit, f)) for f in params)

    def register(draw: Any) -> Any:
        if name not in JITTER_MODELS and len(JITTER_MODELS) >= MAX_MODELS:
            raise TypeError(f"jitter {name!r}: at most {MAX_MODELS} jitter distributions")
        register_schema(JITTER_SCHEMAS, JitterSection, "jitter", name, schema)
        index = list(JITTER_MODELS).index(name) if name in JITTER_MODELS else len(JITTER_MODELS)
        JITTER_MODELS[name] = JitterModel(name, index + 1, draw, pack or default_pack, span)
        _jitter_draws.cache_clear()
        return draw

    return register


def loss(name: str) -> LossModel:
    """The registered loss model ``name`` (a ``"file.py:name"`` reference: its name)."""
    return LOSS_MODELS[name.rpartition(":")[2]]


def jitter(name: str) -> JitterModel:
    """The registered jitter distribution ``name``."""
    return JITTER_MODELS[name.rpartition(":")[2]]


def _address(what: str, name: str, draw: Any, signature: Any) -> FunctionAddress:
    try:
        return FunctionAddress(draw, signature)
    except Exception as exc:  # a user's draw may fail to compile in any way: one line
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ConfigError(
            f"{what} {name!r}: its draw does not compile as {signature}: {first}"
        ) from exc


def _padded(addresses: list[FunctionAddress]) -> tuple[FunctionAddress, ...]:
    return tuple(addresses + [addresses[0]] * (MAX_MODELS - len(addresses)))


@functools.cache
def _loss_draws() -> tuple[FunctionAddress, ...]:
    return _padded(
        [_address("loss model", m.name, m.draw, LOSS_SIGNATURE) for m in LOSS_MODELS.values()]
    )


@functools.cache
def _jitter_draws() -> tuple[FunctionAddress, ...]:
    return _padded(
        [_address("jitter", m.name, m.draw, JITTER_SIGNATURE) for m in JITTER_MODELS.values()]
    )


def loss_draws() -> tuple[FunctionAddress, ...]:
    """The draws of every loss model by code, padded to :data:`MAX_MODELS`."""
    return _loss_draws()


def jitter_draws() -> tuple[FunctionAddress, ...]:
    """The draws of every jitter distribution by code - 1, padded to :data:`MAX_MODELS`."""
    return _jitter_draws()
