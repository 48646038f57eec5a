"""``[controller]`` and ``[fallback]``: which law runs, at what rate; the gains are the law's.

The keys not declared here are the gains, validated by the law's own ``Params`` model
(:mod:`platoonlab.control.registry`) when the document is parsed.
"""

from __future__ import annotations

from pydantic import Field

from platoonlab.config.base import OpenSection, Rate, Tau


class ControllerSection(OpenSection):
    """``[controller]``: common keys here, the gains validated by the controller's model."""

    kind: str = "linear"
    rate: Rate | None = Field(default=None, description="high-level rate [Hz]; none: every step")
    delay_own_state: bool = Field(default=True, description="own states also delayed by Δ")
    assumed_tau: Tau | None = Field(default=None, description="τ the controller believes [s]")


class FallbackSection(OpenSection):
    """``[fallback]``: the controller used when neighbour data times out (ACC by default)."""

    kind: str = "acc"
