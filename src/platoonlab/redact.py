"""Secrets never reach an output: one redaction for every file and log line we write.

:func:`redact` returns a copy of a JSON-like document (a config's ``to_dict()``, a summary,
a bag's metadata) with the value of every secret field replaced by :data:`REDACTED`: the
fields named in :data:`SECRET_FIELDS` (``[runtime] key`` is the one the config has), at any
depth. :func:`redact_text` removes from a text every secret this process has seen
(:func:`remember`: the platoon key, keyring material) and every ``key = "..."`` or
``"key": "..."`` assignment, for log lines and error messages.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from typing import Any

REDACTED = "<redacted>"
SECRET_FIELDS = frozenset({"key", "secret", "token", "password"})
"""Field names whose string values are secrets wherever they occur."""
MIN_SECRET = 8
"""Shorter strings are never remembered as secrets (they would redact ordinary words)."""

_seen: set[str] = set()
_ASSIGNMENT = re.compile(
    r"""(?P<name>["']?\b(?:key|secret|token|password)\b["']?\s*[:=]\s*)(?P<q>["'])[^"']*(?P=q)""",
    re.IGNORECASE,
)


def remember(secret: str | bytes) -> None:
    """Treat ``secret`` as one from now on: :func:`redact_text` removes it."""
    text = secret.decode(errors="replace") if isinstance(secret, bytes) else secret
    if len(text) >= MIN_SECRET:
        _seen.add(text)


def _secret(name: Any, value: Any) -> bool:
    return str(name).lower() in SECRET_FIELDS and isinstance(value, str | bytes)


def redact(doc: Any, *, drop: bool = False) -> Any:
    """A copy of ``doc`` with every secret field's value replaced (module docstring);
    with ``drop`` the secret fields are left out (a config document to be loaded again)."""
    if isinstance(doc, Mapping):
        return {
            k: REDACTED if _secret(k, v) else redact(v, drop=drop)
            for k, v in doc.items()
            if not (drop and _secret(k, v))
        }
    if isinstance(doc, list | tuple):
        return [redact(v, drop=drop) for v in doc]
    if isinstance(doc, str):
        return redact_text(doc) if _seen else doc
    return doc


def redact_text(text: str) -> str:
    """``text`` without the secrets seen so far and without ``key = "..."`` values."""
    for secret in sorted(_seen, key=len, reverse=True):
        text = text.replace(secret, REDACTED)
    return _ASSIGNMENT.sub(lambda m: f"{m['name']}{m['q']}{REDACTED}{m['q']}", text)
