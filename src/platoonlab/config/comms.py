"""``[comms]``: delay, jitter, beacon rate, packet loss and the per-link overrides.

Units: s, Hz, m; probabilities per packet. The channel models that use these tables are in
:mod:`platoonlab.comms`.

The jitter distribution (``jitter.dist``) and the loss model (``loss_model``) are chosen
from registries: :data:`JITTER_SCHEMAS` and :data:`LOSS_SCHEMAS` map a name to the Section
schema of its parameters, and :mod:`platoonlab.comms.models` registers the compiled draw of
each beside it. A model of a user's module is registered with
:func:`platoonlab.comms.models.loss_model` (or ``jitter_model``) and named in the config as
``"file.py:name"`` (or ``"package.module:name"``), which imports the module first, as a
leader segment kind is. A loss model's parameters are the table named by
:data:`LOSS_TABLES` (``gilbert_elliott`` for Gilbert–Elliott, ``loss_params`` for every
other model; Bernoulli's one parameter is ``loss``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    SerializeAsAny,
    ValidationError,
    ValidationInfo,
    model_validator,
)

from platoonlab import plugins
from platoonlab.config.base import (
    Delay,
    PosDelay,
    PosDistance,
    Probability,
    Rate,
    Section,
    located,
)
from platoonlab.errors import ConfigError


class JitterSection(Section):
    """Base of every jitter distribution's schema: its ``dist`` and its parameters [s]."""

    dist: str


class UniformJitter(JitterSection):
    dist: Literal["uniform"]
    max: Delay = Field(description="extra delay drawn from U(0, max) [s]")


class NormalJitter(JitterSection):
    dist: Literal["normal"]
    std: Delay = Field(description="std of the extra delay (total delay kept >= 0) [s]")


class ExponentialJitter(JitterSection):
    dist: Literal["exponential"]
    mean: Delay = Field(description="mean of the exponential extra delay [s]")


JITTER_SCHEMAS: dict[str, type[JitterSection]] = {
    "uniform": UniformJitter,
    "normal": NormalJitter,
    "exponential": ExponentialJitter,
}
"""Registry: jitter ``dist`` -> the schema of its table (the draw is registered beside it
in :data:`platoonlab.comms.models.JITTER_MODELS`)."""

JITTER_KINDS = tuple(JITTER_SCHEMAS)
"""The built-in ``dist`` names."""
Jitter = JitterSection
"""A validated jitter: an instance of its distribution's schema."""


class LossParams(Section):
    """Base of the parameter table of a loss model."""


class GilbertElliott(LossParams):
    """Two-state Markov loss: per packet, good→bad with ``p_gb``, bad→good with ``p_bg``."""

    p_gb: Probability
    p_bg: Probability
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0


class DistanceLoss(LossParams):
    """Loss growing with the sender–receiver distance ``d``: a packet arrives with the
    probability of Nakagami-m fading with m = 3 (Killat and Hartenstein, "An empirical model
    for probability of packet reception in vehicular ad hoc networks", EURASIP J. Wireless
    Commun. Netw. 2009), ``exp(-3 x^2) (1 + 3 x^2 + 4.5 x^4)`` with ``x = d / range``."""

    range: PosDistance = Field(
        description="communication range R [m]: 96 % of packets arrive at R/2, 42 % at R"
    )


LOSS_SCHEMAS: dict[str, type[LossParams] | None] = {
    "bernoulli": None,
    "gilbert-elliott": GilbertElliott,
    "distance": DistanceLoss,
}
"""Registry: loss model name -> the schema of its parameter table (``None``: the model's
parameter is ``loss``). The draws are in :data:`platoonlab.comms.models.LOSS_MODELS`."""

LOSS_TABLES: dict[str, str] = {"gilbert-elliott": "gilbert_elliott"}
"""The ``[comms]`` key of a loss model's table where it is not ``loss_params``."""


def loss_table(model: str) -> str:
    """The key of the parameter table of loss model ``model`` (its registered name)."""
    return LOSS_TABLES.get(model, "loss_params")


def register_schema(
    registry: dict[str, Any], base: type[Section], what: str, name: str, schema: Any
) -> None:
    """Put ``schema`` (a subclass of ``base``, or ``None`` for a loss model without a table)
    in ``registry`` under ``name``."""
    if schema is not None and not (isinstance(schema, type) and issubclass(schema, base)):
        raise TypeError(
            f"{what} {name!r}: the schema must subclass platoonlab.config.{base.__name__}"
        )
    registry[name] = schema


def model_name(name: str) -> str:
    """The registered name of a model: ``"file.py:outage"`` -> ``"outage"``."""
    return name.rpartition(":")[2]


def resolve(registry: dict[str, Any], name: str, base_dir: Path | None, field: str) -> str:
    """The registered name of the channel model ``name`` (:func:`platoonlab.plugins.resolve`)."""
    how = "platoonlab.comms.loss_model / jitter_model"
    return plugins.resolve(registry, name, base_dir, field, what="model", how=how)


def _base_dir(info: ValidationInfo) -> Path | None:
    ctx = info.context
    return ctx.get("base_dir") if isinstance(ctx, dict) else None


def _jitter(value: Any, base_dir: Path | None, prefix: tuple[int | str, ...]) -> Any:
    """A ``jitter`` table validated by the schema its ``dist`` names."""
    if not isinstance(value, dict):
        return value  # None, an instance, or a wrong type the field's check reports
    dist = value.get("dist")
    where = ".".join(str(p) for p in prefix)
    if dist is None:
        raise ValueError(f"{where}.dist: required key is missing")
    if not isinstance(dist, str):
        raise ValueError(f"{where}.dist: must be a string, got {dist!r}")
    try:
        name = resolve(JITTER_SCHEMAS, dist, base_dir, f"{where}.dist")
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    try:
        jit = JITTER_SCHEMAS[name].model_validate({**value, "dist": name})
    except ValidationError as exc:
        raise located(exc, prefix) from None
    return jit if name == dist else jit.model_copy(update={"dist": dist})


def _loss_params(
    model: str, data: dict[str, Any], base_dir: Path | None, prefix: tuple[int | str, ...]
) -> dict[str, Any]:
    """``data`` (a ``[comms]`` or link table) with the parameter table of ``model``
    validated by its schema; a table of another model is an error."""
    where = ".".join(str(p) for p in prefix)
    try:
        name = resolve(
            LOSS_SCHEMAS, model, base_dir, f"{where}.loss_model" if where else "loss_model"
        )
    except ConfigError as exc:
        raise ValueError(str(exc)) from None
    key = loss_table(name)
    for other in ("gilbert_elliott", "loss_params"):
        if other != key and data.get(other) is not None:
            raise ValueError(
                f"{where + '.' if where else ''}{other}: not a parameter of loss model {model!r}"
                f" (its table is {key!r})"
            )
    schema = LOSS_SCHEMAS[name]
    table = data.get(key)
    if schema is None:
        if table is not None:
            raise ValueError(
                f"{where + '.' if where else ''}{key}: loss model {model!r} takes none"
            )
        return data
    if isinstance(table, dict):
        try:
            return {**data, key: schema.model_validate(table)}
        except ValidationError as exc:
            raise located(exc, (*prefix, key)) from None
    return data


def _link(entry: Any, model: Any, base_dir: Path | None, where: tuple[int | str, ...]) -> Any:
    """A ``[[comms.links]]`` entry with its jitter and loss-model tables validated (its own
    loss model, else ``model``, that of ``[comms]``)."""
    if not isinstance(entry, dict):
        return entry
    out = {**entry, "jitter": _jitter(entry.get("jitter"), base_dir, (*where, "jitter"))}
    own = out.get("loss_model")
    effective = own if own is not None else model
    return _loss_params(effective, out, base_dir, where) if isinstance(effective, str) else out


class LinkSection(Section):
    """Per-link override of ``[comms]`` for the link ``from -> to``."""

    sender: int = Field(alias="from", ge=0)
    receiver: int = Field(alias="to", ge=0)
    delay: Delay | None = None
    jitter: SerializeAsAny[JitterSection] | None = None
    rate: Rate | None = None
    loss: Annotated[float, Field(ge=0, lt=1)] | None = None
    loss_model: str | None = None
    gilbert_elliott: SerializeAsAny[LossParams] | None = None
    loss_params: SerializeAsAny[LossParams] | None = None


class CommsSection(Section):
    delay: Delay = Field(default=0.0, description="uniform delay Δ [s]")
    jitter: SerializeAsAny[JitterSection] | None = None
    rate: Rate | None = Field(default=None, description="beacon rate [Hz]; none: every step")
    loss: Annotated[float, Field(ge=0, lt=1)] = Field(default=0.0, description="Bernoulli p")
    loss_model: str = Field(default="bernoulli", description="a registered loss model")
    gilbert_elliott: SerializeAsAny[LossParams] | None = None
    loss_params: SerializeAsAny[LossParams] | None = None
    stale: Literal["hold", "predict"] = "hold"
    timeout: PosDelay | None = Field(default=None, description="age after which to fall back [s]")
    seed: int = 0
    links: tuple[LinkSection, ...] = Field(default=(), strict=False)

    @model_validator(mode="before")
    @classmethod
    def _models(cls, data: Any, info: ValidationInfo) -> Any:
        """Each jitter and loss-model table validated by the schema its name registers
        (the link overrides with the model they end up using)."""
        if not isinstance(data, dict):
            return data
        base_dir = _base_dir(info)
        out = {**data, "jitter": _jitter(data.get("jitter"), base_dir, ("jitter",))}
        model = out.get("loss_model", "bernoulli")
        if isinstance(model, str):
            out = _loss_params(model, out, base_dir, ())
        links = out.get("links")
        if isinstance(links, list | tuple):
            fixed: list[Any] = []
            for k, entry in enumerate(links):
                fixed.append(_link(entry, model, base_dir, ("links", k)))
            out["links"] = fixed
        return out

    @model_validator(mode="after")
    def _check(self) -> CommsSection:
        name = model_name(self.loss_model)
        key = loss_table(name)
        if LOSS_SCHEMAS.get(name) is not None and getattr(self, key) is None:
            raise ValueError(f"{key}: required when loss_model = {self.loss_model!r}")
        for k, link in enumerate(self.links):
            model = link.loss_model or self.loss_model
            lname = model_name(model)
            lkey = loss_table(lname)
            if LOSS_SCHEMAS.get(lname) is not None and (
                getattr(link, lkey) is None
                and (model != self.loss_model or getattr(self, lkey) is None)
            ):
                raise ValueError(f"links[{k}].{lkey}: required for {model!r}")
        return self
