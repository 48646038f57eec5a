"""The public error formatter of the config: pydantic errors as ``path: rule, got value``.

Every table, inside or outside this package (the sweep spec, the GCS's run-time gains, the
``[sumo]`` and ``[ros1]`` resolvers), reports a failed validation through
:func:`format_validation`, so that every message reads the same::

    controller.kp: must be > 0, got -0.1
    comms.links[0].from: required key is missing
    sumo.cut_in: unknown key (and 1 more)
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from typing import Any

from pydantic import ValidationError

from platoonlab.config.leader import SEGMENT_KINDS
from platoonlab.errors import ConfigError
from platoonlab.redact import REDACTED, SECRET_FIELDS


def key_text(key: str) -> str:
    """A key as it appears in a dotted path: quoted (JSON escapes) unless plain printable."""
    plain = key and key.isprintable() and not any(c in key for c in ".[] \"'")
    return key if plain else json.dumps(key)


def format_location(loc: Sequence[int | str]) -> str:
    """A pydantic error location as a dotted path (``leader.segments[0].value``), without
    the tags pydantic adds for a discriminated union (a segment's kind)."""
    out = ""
    for k, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif k > 0 and isinstance(loc[k - 1], int) and part in SEGMENT_KINDS:
            continue  # the tag of a discriminated union, not a field
        else:
            out += ("." if out else "") + key_text(part)
    return out


_TYPE_NAMES = {
    "int_type": "an integer",
    "float_type": "a number",
    "bool_type": "true or false",
    "string_type": "a string",
    "dict_type": "a table",
    "model_type": "a table",
    "list_type": "a list",
    "tuple_type": "a list",
    "int_from_float": "an integer",
}


def format_error(err: Mapping[str, Any], prefix: str = "") -> str:
    """One pydantic error (an item of ``ValidationError.errors()``) as ``path: rule``.

    The value of a secret field (:data:`platoonlab.redact.SECRET_FIELDS`) is never shown.
    """
    loc = format_location(err["loc"])
    kind = err["type"]
    ctx = err.get("ctx") or {}
    value = err.get("input")
    if err["loc"] and str(err["loc"][-1]).lower() in SECRET_FIELDS:
        value = REDACTED  # a key that fails validation is still a secret
    msg: str
    if kind == "value_error":
        # Our own model validators write "field: rule"; lift the field into the path.
        text = str(ctx.get("error", err["msg"]))
        field, sep, rule = text.partition(": ")
        if sep and " " not in field:
            loc = f"{loc}.{field}" if loc else field
            msg = rule
        else:
            msg = text
    elif kind == "extra_forbidden":
        msg = "unknown key"
    elif kind == "finite_number":
        msg = f"must be finite, got {value!r}"
    elif kind == "missing":
        msg = "required key is missing"
    elif kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal"):
        op = {
            "greater_than": ">",
            "greater_than_equal": ">=",
            "less_than": "<",
            "less_than_equal": "<=",
        }[kind]
        bound = next(iter(ctx.values()))
        msg = f"must be {op} {bound:g}, got {value!r}"
    elif kind in _TYPE_NAMES:
        msg = f"must be {_TYPE_NAMES[kind]}, got {value!r}"
    elif kind in ("literal_error", "union_tag_invalid"):
        expected = ctx.get("expected") or ctx.get("expected_tags", "")
        got = ctx.get("tag", value)
        msg = f"must be one of {expected}, got {got!r}"
    elif kind == "union_tag_not_found":
        msg = f"needs the key {ctx.get('discriminator', 'kind')!s}"
    elif kind in {"too_short", "too_long"}:
        msg = f"wrong number of items, got {value!r}"
    else:
        msg = f"{err['msg'].lower()}, got {value!r}"
    path = ".".join(p for p in (prefix, loc) if p)
    return f"{path}: {msg}" if path else msg


def format_validation(exc: ValidationError, prefix: str = "") -> ConfigError:
    """One :class:`ConfigError` for a pydantic ``exc``: its first error as ``path: rule``
    (``prefix`` leads the path: ``"sumo"`` gives ``sumo.cut_in.at: ...``), then how many
    more there were.
    """
    # An unknown key usually explains a "missing" one next to it (a typo): report it first.
    errors = sorted(exc.errors(include_url=False), key=lambda e: e["type"] != "extra_forbidden")
    first = format_error(errors[0], prefix)
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return ConfigError(first + more)
