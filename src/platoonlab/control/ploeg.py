"""The CACC of Ploeg et al., "Design and experimental evaluation of cooperative adaptive
cruise control", IEEE ITSC 2011."""

from __future__ import annotations

from typing import ClassVar

from platoonlab.control.params import PloegGains
from platoonlab.control.registry import register


@register
class PloegController:
    kind: ClassVar[str] = "ploeg"
    Params: ClassVar[type[PloegGains]] = PloegGains
