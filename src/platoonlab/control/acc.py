"""Adaptive cruise control on the vehicle's own sensors (also the CACC fallback)."""

from __future__ import annotations

from typing import ClassVar

from platoonlab.control.params import AccGains
from platoonlab.control.registry import register


@register
class AccController:
    kind: ClassVar[str] = "acc"
    Params: ClassVar[type[AccGains]] = AccGains
