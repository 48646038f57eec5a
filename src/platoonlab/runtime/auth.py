"""Message authentication: HMAC-SHA256 over the key expression, sequence number and payload.

The attachment of every message is ``seq (8 bytes, big endian) || MAC (32 bytes)`` with
``MAC = HMAC-SHA256(key, key_expr || 0x00 || seq || payload)``. Binding the key expression
stops a valid message of vehicle 1 from being replayed as vehicle 2's; the sequence number,
strictly increasing per key expression, stops replays. Pure code: no I/O.
"""

from __future__ import annotations

import enum
import hmac
import os
import secrets
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field

from platoonlab.errors import ConfigError

MAC_SIZE = 32
ATTACHMENT_SIZE = 8 + MAC_SIZE


class Verdict(enum.Enum):
    """Outcome of checking one message."""

    OK = "ok"
    FORGED = "forged"
    REPLAYED = "replayed"
    MALFORMED = "malformed"


def mac(key: bytes, key_expr: str, seq: int, payload: bytes) -> bytes:
    """The 32-byte HMAC-SHA256 of one message."""
    # hmac.digest: OpenSSL's one-shot HMAC, several times faster than hmac.new().
    return hmac.digest(key, key_expr.encode() + b"\0" + struct.pack(">Q", seq) + payload, "sha256")


def attachment(key: bytes, key_expr: str, seq: int, payload: bytes) -> bytes:
    """The attachment sent with ``payload``: ``seq || MAC``."""
    return struct.pack(">Q", seq) + mac(key, key_expr, seq, payload)


@dataclass
class Verifier:
    """Checks attachments and remembers the newest accepted ``seq`` per key expression."""

    key: bytes
    last: dict[str, int] = field(default_factory=dict)
    counts: dict[Verdict, int] = field(default_factory=lambda: dict.fromkeys(Verdict, 0))

    def check(self, key_expr: str, payload: bytes, attached: bytes | None) -> Verdict:
        """Verdict on one message (counted, and its ``seq`` remembered when OK)."""
        verdict, seq = self.verify(key_expr, payload, attached)
        if verdict is Verdict.OK:
            self.accept(key_expr, seq)
        else:
            self.counts[verdict] += 1
        return verdict

    def verify(self, key_expr: str, payload: bytes, attached: bytes | None) -> tuple[Verdict, int]:
        """Verdict and ``seq`` of one message, counting and remembering nothing.

        A receiver that still has to decode the payload calls :meth:`accept` only once it
        decoded, so that an authentic but malformed message does not advance the window.
        """
        if attached is None or len(attached) != ATTACHMENT_SIZE:
            return Verdict.FORGED, 0
        (seq,) = struct.unpack(">Q", attached[:8])
        if not hmac.compare_digest(attached[8:], mac(self.key, key_expr, seq, payload)):
            return Verdict.FORGED, seq
        if seq <= self.last.get(key_expr, 0):
            return Verdict.REPLAYED, seq
        return Verdict.OK, seq

    def accept(self, key_expr: str, seq: int) -> None:
        """Count an OK message and remember its ``seq``."""
        self.last[key_expr] = max(seq, self.last.get(key_expr, 0))
        self.counts[Verdict.OK] += 1

    def reject(self, verdict: Verdict) -> None:
        """Count a dropped message."""
        self.counts[verdict] += 1


def resolve_key(key: str | None, key_env: str, environ: Mapping[str, str] | None = None) -> bytes:
    """The platoon key: ``[runtime] key``, else the environment variable ``key_env``."""
    if key is not None:
        return key.encode()
    value = (os.environ if environ is None else environ).get(key_env)
    if value is None:
        raise ConfigError(
            f"runtime.key: not set, and the environment variable {key_env} is empty"
            " (set one, or let `platoonlab launch` make a key)"
        )
    if len(value) < 16:
        raise ConfigError(f"runtime.key_env: {key_env} must hold >= 16 characters")
    return value.encode()


def new_key() -> str:
    """A fresh random key (64 hex characters) for one launch."""
    return secrets.token_hex(32)
