"""Message authentication: per-sender, per-receiver HMAC-SHA256 tags over a fresh header.

Keys (all HMAC-SHA256, RFC 2104, used as a PRF; the same construction as HKDF-Expand,
RFC 5869):

* the platoon secret ``K`` (``[runtime] key`` or the ``key_env`` variable);
* the *sender key* of principal ``s`` (``"gcs"``, ``"vehicle/<i>"``, ``"traffic/<k>"``):
  ``S_s = HMAC(K, "platoonlab/sender/" || s)``;
* the *link key* from ``s`` to receiver ``r``: ``K_{s->r} = HMAC(S_s, "platoonlab/to/" || r)``.

A sender holds its own ``S_s`` and derives every ``K_{s->r}``; a receiver ``r`` holds only the
``K_{s->r}`` of every sender (its :class:`Keyring`, handed out by ``platoonlab launch``). So
vehicle ``j`` can check a message of the GCS or of vehicle ``m``, but cannot make one that
another receiver accepts: that needs ``K_{gcs->r}`` or ``K_{m->r}``, which ``j`` never holds.
Who sent a message is given by its key expression (``.../vehicle/<i>/...`` is vehicle
``i``, ``.../gcs/...`` the GCS: :func:`platoonlab.runtime.keys.sender`); only the GCS can
make a ``gcs/command`` that verifies. A process given the platoon secret itself (a trusted
tool, a host set up by hand) can act as every principal; it checks the GCS's tag, which
every sender adds, so trusted processes that do not know the platoon size (``vehicles``
None: they add the GCS's tag only) still talk to each other.

Attachment (big endian)::

    version (1) | boot (8) | seq (8) | stamp_ns (8) | count (2) | tag_0 ... tag_{count-1}

``boot`` is random per process start, ``seq`` counts the sender's messages on that key
expression from 1 in that boot, ``stamp_ns`` is the send time (wall clock). With receivers
``R = ("gcs", "vehicle/0", ..., "vehicle/<N-1>", "traffic/0", ..., "traffic/<K-1>")``
(K traffic processes, the cut-in intruders of ``[[maneuvers]]``; K = 0 without), tag ``k``
is the first 16 bytes of ``HMAC(K_{s->R[k]}, header || key_expr || 0x00 ||
SHA-256(payload))`` (truncated HMAC, NIST SP 800-107 sec. 5.3.4). The payload is hashed
once however many receivers there are; a receiver checks one tag. Payloads over
:data:`MAX_PAYLOAD` are refused before anything is hashed. Replays are refused by
:class:`ReplayWindow`. Pure code: no I/O.
"""

from __future__ import annotations

import enum
import functools
import hashlib
import hmac
import json
import os
import secrets
import struct
from collections.abc import Mapping
from dataclasses import dataclass, field

from platoonlab.errors import ConfigError, PlatoonlabError
from platoonlab.redact import remember
from platoonlab.runtime import keys
from platoonlab.runtime.replay import ReplayWindow

VERSION = 2
HEADER = struct.Struct(">BQQqH")
"""version, boot, seq, stamp_ns, tag count."""
TAG_SIZE = 16
"""Bytes of each truncated HMAC-SHA256 tag (128 bits)."""
MAX_PAYLOAD = 64 * 1024
"""Largest payload a receiver hashes [bytes]; a LinkStats of 500 links is about 37 kB."""
MAX_TAGS = 1 + 4096
"""Largest tag count accepted (the GCS and up to 4096 vehicles)."""
KEYRING_ENV = "PLATOONLAB_KEYRING"
"""Environment variable through which ``platoonlab launch`` hands a vehicle its keyring."""


class AuthError(PlatoonlabError, ValueError):
    """A message that this process is not allowed to sign, or a bad keyring."""


class Verdict(enum.Enum):
    """Outcome of checking one message."""

    OK = "ok"
    FORGED = "forged"
    REPLAYED = "replayed"
    MALFORMED = "malformed"
    OVERSIZE = "oversize"


def sender_key(secret: bytes, principal: str) -> bytes:
    """``S_s = HMAC-SHA256(K, "platoonlab/sender/" || s)``."""
    return hmac.digest(secret, b"platoonlab/sender/" + principal.encode(), "sha256")


@functools.lru_cache(maxsize=4096)
def link_key(send_key: bytes, receiver: str) -> bytes:
    """``K_{s->r} = HMAC-SHA256(S_s, "platoonlab/to/" || r)`` (cached: a vehicle derives the
    same few keys for every message it signs or checks)."""
    return hmac.digest(send_key, b"platoonlab/to/" + receiver.encode(), "sha256")


def receivers(vehicles: int | None, traffic: int = 0) -> tuple[str, ...]:
    """The receivers every message carries a tag for: the GCS, each vehicle, then each
    traffic process."""
    return (
        "gcs",
        *(keys.principal(i) for i in range(vehicles or 0)),
        *(keys.traffic_principal(k) for k in range(traffic)),
    )


def _slot(principal: str, vehicles: int | None) -> int:
    # The position of a receiver in receivers(): the GCS first, then vehicle i at i + 1,
    # then traffic k at vehicles + 1 + k.
    index = keys.principal_index(principal)
    if index is not None:
        return index + 1
    head, _, tail = principal.partition("/")
    if head == keys.TRAFFIC and tail.isdigit():
        return (vehicles or 0) + 1 + int(tail)
    return 0


def _tag(key: bytes, header: bytes, key_expr: str, digest: bytes) -> bytes:
    # hmac.digest: OpenSSL's one-shot HMAC, several times faster than hmac.new().
    msg = header + key_expr.encode() + b"\0" + digest
    return hmac.digest(key, msg, "sha256")[:TAG_SIZE]


def attachment(
    send_key: bytes,
    key_expr: str,
    payload: bytes,
    *,
    boot: int,
    seq: int,
    stamp_ns: int,
    vehicles: int | None,
    traffic: int = 0,
) -> bytes:
    """The attachment of ``payload`` signed with sender key ``send_key`` (see the module
    docstring). Signing with a key that is not the key expression's sender's makes a forgery:
    that is how the tests attack."""
    to = receivers(vehicles, traffic)
    header = HEADER.pack(VERSION, boot, seq, stamp_ns, len(to))
    digest = hashlib.sha256(payload).digest()
    return header + b"".join(_tag(link_key(send_key, r), header, key_expr, digest) for r in to)


@dataclass(frozen=True)
class Header:
    """The authenticated header of one message."""

    boot: int
    seq: int
    stamp_ns: int


@dataclass(frozen=True)
class Keyring:
    """What one process may sign and check (see the module docstring).

    ``principal`` is who this process is (``"gcs"``, ``"vehicle/<i>"``); ``secret`` (the
    platoon secret) makes it trusted as every sender; otherwise ``send_key`` is its own
    ``S_s`` and ``recv`` its ``K_{s->principal}`` by sender.
    """

    principal: str
    vehicles: int | None
    secret: bytes | None = None
    send_key: bytes | None = None
    recv: Mapping[str, bytes] = field(default_factory=dict)
    traffic: int = 0  # traffic processes tagged for (receivers after the vehicles)

    @classmethod
    def trusted(
        cls, secret: bytes, vehicles: int | None = None, principal: str = "gcs", traffic: int = 0
    ) -> Keyring:
        """A keyring holding the platoon secret: it signs as anyone, checks everything."""
        remember(secret)
        return cls(principal, vehicles, secret=secret, traffic=traffic)

    @classmethod
    def of(cls, secret: bytes, principal: str, vehicles: int, traffic: int = 0) -> Keyring:
        """The restricted keyring of ``principal``: its sender key and its link keys in."""
        recv = {s: link_key(sender_key(secret, s), principal) for s in receivers(vehicles, traffic)}
        return cls(
            principal, vehicles, send_key=sender_key(secret, principal), recv=recv, traffic=traffic
        )

    def signing_key(self, key_expr: str) -> bytes:
        """``S_s`` of the sender of ``key_expr``; :class:`AuthError` when not ours to sign."""
        sender = keys.sender(key_expr)
        if sender is None:
            raise AuthError(f"{key_expr}: not a key expression of a platoon sender")
        if self.secret is not None:
            return sender_key(self.secret, sender)
        if sender != self.principal or self.send_key is None:
            raise AuthError(f"{self.principal} may not send on {key_expr} (sender {sender})")
        return self.send_key

    def sign(self, key_expr: str, payload: bytes, *, boot: int, seq: int, stamp_ns: int) -> bytes:
        """The attachment of ``payload`` on ``key_expr``."""
        return attachment(
            self.signing_key(key_expr),
            key_expr,
            payload,
            boot=boot,
            seq=seq,
            stamp_ns=stamp_ns,
            vehicles=self.vehicles,
            traffic=self.traffic,
        )

    def _receive_key(self, sender: str) -> bytes | None:
        if self.secret is not None:
            return link_key(sender_key(self.secret, sender), "gcs")
        return self.recv.get(sender)

    @staticmethod
    def precheck(payload_size: int, attached: bytes | None) -> Verdict:
        """A first verdict from sizes alone, before any hashing: OVERSIZE, FORGED or OK."""
        if payload_size > MAX_PAYLOAD:
            return Verdict.OVERSIZE
        if attached is None or len(attached) < HEADER.size:
            return Verdict.FORGED
        count = struct.unpack_from(">H", attached, HEADER.size - 2)[0]
        if count > MAX_TAGS or len(attached) != HEADER.size + count * TAG_SIZE:
            return Verdict.FORGED
        return Verdict.OK

    def check(
        self, key_expr: str, payload: bytes, attached: bytes | None
    ) -> tuple[Verdict, Header | None]:
        """Verdict on one message and its authenticated header (None unless OK)."""
        first = self.precheck(len(payload), attached)
        if first is not Verdict.OK or attached is None:
            return first, None
        version, boot, seq, stamp_ns, count = HEADER.unpack_from(attached)
        sender = keys.sender(key_expr)
        # A trusted keyring derives every link key: it checks the GCS's tag, which every
        # sender adds; a restricted one checks its own.
        slot = 0 if self.secret is not None else _slot(self.principal, self.vehicles)
        if version != VERSION or sender is None or not 0 <= slot < count:
            return Verdict.FORGED, None
        key = self._receive_key(sender)
        if key is None:
            return Verdict.FORGED, None
        header = attached[: HEADER.size]
        tag = attached[HEADER.size + slot * TAG_SIZE : HEADER.size + (slot + 1) * TAG_SIZE]
        expected = _tag(key, header, key_expr, hashlib.sha256(payload).digest())
        if not hmac.compare_digest(tag, expected):
            return Verdict.FORGED, None
        return Verdict.OK, Header(boot, seq, stamp_ns)

    # ------------------------------------------------------------------ hand-over
    def to_env(self) -> str:
        """The keyring as the value of :data:`KEYRING_ENV` (hex JSON; never the secret)."""
        if self.secret is not None:
            raise AuthError("a trusted keyring is the secret itself: hand over the secret")
        assert self.send_key is not None
        return json.dumps(
            {
                "principal": self.principal,
                "vehicles": self.vehicles,
                "traffic": self.traffic,
                "send": self.send_key.hex(),
                "recv": {s: k.hex() for s, k in self.recv.items()},
            }
        )

    @classmethod
    def from_env(cls, text: str) -> Keyring:
        """The keyring :meth:`to_env` wrote; :class:`AuthError` if it is not one."""
        try:
            doc = json.loads(text)
            return cls(
                str(doc["principal"]),
                int(doc["vehicles"]),
                send_key=bytes.fromhex(doc["send"]),
                recv={str(s): bytes.fromhex(k) for s, k in doc["recv"].items()},
                traffic=int(doc.get("traffic", 0)),
            )
        except (ValueError, KeyError, TypeError, AttributeError) as exc:
            raise AuthError(f"{KEYRING_ENV}: not a keyring ({exc})") from None


@dataclass
class Verifier:
    """Checks attachments of one subscription: MAC, size, freshness and replays.

    Counts every verdict per sender principal (``counts[sender][verdict]``).
    """

    keyring: Keyring
    window: ReplayWindow = field(default_factory=ReplayWindow)
    counts: dict[str, dict[Verdict, int]] = field(default_factory=dict)

    def count(self, key_expr: str, verdict: Verdict) -> None:
        """Count one verdict for the sender of ``key_expr``."""
        sender = keys.sender(key_expr) or "?"
        per = self.counts.setdefault(sender, dict.fromkeys(Verdict, 0))
        per[verdict] += 1

    def check(
        self, key_expr: str, payload: bytes, attached: bytes | None, now_ns: int
    ) -> tuple[Verdict, Header | None]:
        """The verdict on one message received at ``now_ns`` (not counted yet: the caller
        counts it with :meth:`count` once it decoded, so a malformed message is MALFORMED)."""
        verdict, header = self.keyring.check(key_expr, payload, attached)
        if verdict is not Verdict.OK or header is None:
            return verdict, None
        if not self.window.accept(key_expr, header.boot, header.seq, header.stamp_ns, now_ns):
            return Verdict.REPLAYED, None
        return Verdict.OK, header

    def totals(self) -> dict[Verdict, int]:
        """Counts summed over senders."""
        out = dict.fromkeys(Verdict, 0)
        for per in list(self.counts.values()):
            for verdict, n in list(per.items()):
                out[verdict] += n
        return out


def resolve_key(key: str | None, key_env: str, environ: Mapping[str, str] | None = None) -> bytes:
    """The platoon secret: ``[runtime] key``, else the environment variable ``key_env``."""
    if key is not None:
        remember(key)
        return key.encode()
    value = (os.environ if environ is None else environ).get(key_env)
    if value is None:
        raise ConfigError(
            f"runtime.key: not set, and the environment variable {key_env} is empty"
            " (set one, or let `platoonlab launch` make a key)"
        )
    if len(value) < 16:
        raise ConfigError(f"runtime.key_env: {key_env} must hold >= 16 characters")
    remember(value)
    return value.encode()


def resolve_keyring(
    key: str | None,
    key_env: str,
    principal: str,
    vehicles: int,
    environ: Mapping[str, str] | None = None,
    traffic: int = 0,
) -> Keyring:
    """This process's keyring: the one in :data:`KEYRING_ENV` (as ``platoonlab launch``
    hands it over), else trusted with the platoon secret (:func:`resolve_key`)."""
    env = os.environ if environ is None else environ
    text = env.get(KEYRING_ENV)
    if text:
        ring = Keyring.from_env(text)
        remember(text)
        if ring.send_key is not None:
            remember(ring.send_key.hex())
        if ring.principal != principal or (ring.vehicles, ring.traffic) != (vehicles, traffic):
            raise AuthError(
                f"{KEYRING_ENV}: the keyring of {ring.principal} ({ring.vehicles} vehicles,"
                f" {ring.traffic} traffic), not of {principal} ({vehicles} vehicles,"
                f" {traffic} traffic)"
            )
        return ring
    return Keyring.trusted(resolve_key(key, key_env, env), vehicles, principal, traffic)


def new_key() -> str:
    """A fresh random key (64 hex characters) for one launch."""
    return secrets.token_hex(32)


def new_boot() -> int:
    """A random 64-bit boot id (one per process start)."""
    return int.from_bytes(os.urandom(8), "big")


__all__ = [
    "MAX_PAYLOAD",
    "AuthError",
    "Header",
    "Keyring",
    "Verdict",
    "Verifier",
    "attachment",
    "link_key",
    "new_boot",
    "new_key",
    "receivers",
    "resolve_key",
    "resolve_keyring",
    "sender_key",
]
