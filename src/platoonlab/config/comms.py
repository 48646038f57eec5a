"""``[comms]``: delay, jitter, beacon rate, packet loss and the per-link overrides.

Units: s, Hz; probabilities per packet. The channel models that use these tables are in
:mod:`platoonlab.comms`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from platoonlab.config.base import Delay, PosDelay, Probability, Rate, Section


class UniformJitter(Section):
    dist: Literal["uniform"]
    max: Delay = Field(description="extra delay drawn from U(0, max) [s]")


class NormalJitter(Section):
    dist: Literal["normal"]
    std: Delay = Field(description="std of the extra delay (total delay kept >= 0) [s]")


class ExponentialJitter(Section):
    dist: Literal["exponential"]
    mean: Delay = Field(description="mean of the exponential extra delay [s]")


JITTER_KINDS = ("uniform", "normal", "exponential")
"""The ``dist`` tags of :data:`Jitter`."""
Jitter = Annotated[UniformJitter | NormalJitter | ExponentialJitter, Field(discriminator="dist")]


class GilbertElliott(Section):
    """Two-state Markov loss: per packet, good→bad with ``p_gb``, bad→good with ``p_bg``."""

    p_gb: Probability
    p_bg: Probability
    loss_good: Probability = 0.0
    loss_bad: Probability = 1.0


class LinkSection(Section):
    """Per-link override of ``[comms]`` for the link ``from -> to``."""

    sender: int = Field(alias="from", ge=0)
    receiver: int = Field(alias="to", ge=0)
    delay: Delay | None = None
    jitter: Jitter | None = None
    rate: Rate | None = None
    loss: Annotated[float, Field(ge=0, lt=1)] | None = None
    loss_model: Literal["bernoulli", "gilbert-elliott"] | None = None
    gilbert_elliott: GilbertElliott | None = None


class CommsSection(Section):
    delay: Delay = Field(default=0.0, description="uniform delay Δ [s]")
    jitter: Jitter | None = None
    rate: Rate | None = Field(default=None, description="beacon rate [Hz]; none: every step")
    loss: Annotated[float, Field(ge=0, lt=1)] = Field(default=0.0, description="Bernoulli p")
    loss_model: Literal["bernoulli", "gilbert-elliott"] = "bernoulli"
    gilbert_elliott: GilbertElliott | None = None
    stale: Literal["hold", "predict"] = "hold"
    timeout: PosDelay | None = Field(default=None, description="age after which to fall back [s]")
    seed: int = 0
    links: tuple[LinkSection, ...] = Field(default=(), strict=False)

    @model_validator(mode="after")
    def _check(self) -> CommsSection:
        if self.loss_model == "gilbert-elliott" and self.gilbert_elliott is None:
            raise ValueError("gilbert_elliott: required when loss_model = 'gilbert-elliott'")
        for k, link in enumerate(self.links):
            model = link.loss_model or self.loss_model
            if (
                model == "gilbert-elliott"
                and (link.gilbert_elliott or self.gilbert_elliott) is None
            ):
                raise ValueError(f"links[{k}].gilbert_elliott: required for 'gilbert-elliott'")
        return self
