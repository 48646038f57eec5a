"""Bounded request bodies: at most :data:`MAX_BODY` bytes, JSON nested at most :data:`MAX_DEPTH`.

A command is a small flat object (``{"command": ..., "gains": {...}}``, two levels), so the
limits are far above anything the page sends and far below what could hurt the server:
:func:`loads` refuses a deeper document before :func:`json.loads` recurses into it (whose
C scanner raises ``RecursionError`` at about a thousand levels).
"""

from __future__ import annotations

import json
import re
from typing import Any

from platoonlab.errors import InputError

MAX_BODY = 64 * 1024
"""Largest request body the GCS reads [bytes]; a larger one is refused with 413."""
MAX_DEPTH = 8
"""Deepest nesting of arrays and objects accepted in a JSON body [-]."""

_TOKENS = re.compile(rb'"(?:[^"\\]|\\.)*"|[\[\]{}]', re.DOTALL)


def depth(data: bytes) -> int:
    """The deepest nesting of ``[`` and ``{`` in ``data``, brackets inside strings skipped.

    Unbalanced input is counted as it comes (the JSON parser refuses it afterwards).
    """
    level = deepest = 0
    for match in _TOKENS.finditer(data):
        token = match.group()
        if token in (b"[", b"{"):
            level += 1
            deepest = max(deepest, level)
        elif token in (b"]", b"}"):
            level -= 1
    return deepest


def loads(data: bytes, where: str = "command") -> Any:
    """The JSON document in ``data``; :class:`InputError` when too deep or not JSON."""
    if depth(data) > MAX_DEPTH:
        raise InputError(f"{where}: JSON nested deeper than {MAX_DEPTH} levels")
    try:
        return json.loads(data)
    except (ValueError, RecursionError):
        raise InputError(f"{where}: body is not JSON") from None
