"""The Zenoh bus: signed CDR messages out, verified and decoded messages in.

Every process opens one :class:`Bus` in a ``with`` block. :meth:`Bus.publish` encodes a
``platoonlab_msgs`` object, signs it with this process's :class:`~.auth.Keyring` and hands
the same bytes to the recorder; :meth:`Bus.subscribe` checks sizes, verifies, decodes and
timestamps what comes in and calls the handler from Zenoh's thread. Oversize, forged,
replayed and malformed messages are counted per sender (:meth:`Bus.sender_counts`) and
dropped; they never reach a handler.

Bounded work under a flood: a subscription looks at the payload's length before copying
or hashing it (:data:`~.auth.MAX_PAYLOAD`), and at the attachment's before reading it, so a
forged 1 MB message costs a length and a counter. (Zenoh 1.x's
``transport/link/rx/max_message_size`` did not stop 1 MB messages on loopback in our test,
so the cap is ours.)
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from platoonlab.errors import InputError
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.auth import (
    MAX_PAYLOAD,
    MAX_TAGS,
    TAG_SIZE,
    Keyring,
    Verdict,
    Verifier,
    new_boot,
)
from platoonlab.runtime.clock import wall_ns

MAX_ATTACHMENT = 64 + MAX_TAGS * TAG_SIZE
"""Largest attachment looked at [bytes]."""

Record = Callable[[str, str, bytes, int], None]
"""``record(bag_topic, msgtype, cdr_bytes, timestamp_ns)``."""


@dataclass(frozen=True)
class Received:
    """One verified message: its key expression, decoded object, bytes and receive stamp."""

    key: str
    vehicle: int | None
    topic: str
    msg: Any
    data: bytes
    rx_ns: int
    attached: bytes | None = None  # the attachment as received (to replay it, in tests)


def zenoh_config(
    listen: Sequence[str],
    connect: Sequence[str],
    multicast: bool = False,
    extra: Mapping[str, Any] | None = None,
) -> zenoh.Config:
    """A peer configuration with explicit endpoints (multicast scouting off by default);
    ``extra`` sets more Zenoh keys (``{"transport/link/tls/root_ca_certificate": "ca.pem"}``,
    see the README's platform section)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    for path, value in (extra or {}).items():
        cfg.insert_json5(path, json.dumps(value))
    return cfg


class Bus:
    """A Zenoh session that signs, verifies, decodes and records ``platoonlab_msgs``."""

    def __init__(
        self,
        listen: Sequence[str],
        connect: Sequence[str],
        key: bytes | Keyring,
        *,
        multicast: bool = False,
        record: Record | None = None,
        vehicles: int | None = None,
        zenoh_extra: Mapping[str, Any] | None = None,
    ) -> None:
        """``key`` is this process's keyring, or the platoon secret (trusted as everyone;
        then ``vehicles`` says how many vehicles' tags to add to what it sends)."""
        self._cfg = zenoh_config(listen, connect, multicast, zenoh_extra)
        self.keyring = key if isinstance(key, Keyring) else Keyring.trusted(key, vehicles)
        self.record = record
        self._verifiers: list[Verifier] = []
        self._session: Any = None
        self._publishers: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._subscribers: list[Any] = []
        # A restarted process is a new boot: its counters start again from 1 and its
        # receivers tell it from its previous life by the boot id.
        self.boot = new_boot()

    def __enter__(self) -> Bus:
        self._session = zenoh.open(self._cfg)
        return self

    def __exit__(self, *exc: object) -> None:
        for sub in self._subscribers:
            sub.undeclare()
        for pub in self._publishers.values():
            pub.undeclare()
        self._subscribers.clear()
        self._publishers.clear()
        if self._session is not None:
            self._session.close()
            self._session = None

    def declare(self, key_expr: str) -> None:
        """Declare the publisher of ``key_expr`` now rather than at its first message, for
        a topic whose first message is urgent (a maneuver request: launched on a loaded
        machine, the first request was answered 0.3-0.75 s after it was sent with a lazy
        publisher, 0.27 s with one declared at start; later messages take about a tick)."""
        if key_expr not in self._publishers:
            self._publishers[key_expr] = self._session.declare_publisher(key_expr)

    def next_seq(self, key_expr: str) -> int:
        """The sequence number the next message on ``key_expr`` will carry."""
        return self._seq.get(key_expr, 0) + 1

    def send(self, key_expr: str, name: str, **fields: Any) -> Any:
        """Build, sign, send and record a ``name`` message; ``seq`` and ``stamp_ns`` are set."""
        message = msgs.make(name, seq=self.next_seq(key_expr), stamp_ns=wall_ns(), **fields)
        self.publish(key_expr, message)
        return message

    def publish(self, key_expr: str, message: Any, *, stamp_ns: int | None = None) -> bytes:
        """Sign and send one message (its ``seq`` field must be :meth:`next_seq`)."""
        data = msgs.encode(message)
        self.publish_raw(key_expr, data, seq=int(message.seq), stamp_ns=int(message.stamp_ns))
        if self.record is not None:
            stamp = int(stamp_ns if stamp_ns is not None else message.stamp_ns)
            self.record(keys.bag_topic(key_expr), message.__msgtype__, data, stamp)
        return data

    def publish_raw(
        self,
        key_expr: str,
        data: bytes,
        *,
        seq: int,
        stamp_ns: int | None = None,
        attached: bytes | None = None,
    ) -> None:
        """Send bytes as they are, signed with this boot, ``seq`` and ``stamp_ns`` (now when
        None); ``attached`` overrides the signature (tests, attacks).

        :class:`~.auth.AuthError` when this process may not send on ``key_expr``.
        """
        if attached is None:
            stamp = wall_ns() if stamp_ns is None else stamp_ns
            att = self.keyring.sign(key_expr, data, boot=self.boot, seq=seq, stamp_ns=stamp)
        else:
            att = attached
        pub = self._publishers.get(key_expr)
        if pub is None:
            pub = self._session.declare_publisher(key_expr)
            self._publishers[key_expr] = pub
        self._seq[key_expr] = max(seq, self._seq.get(key_expr, 0))
        pub.put(data, attachment=att)

    def subscribe(self, pattern: str, handler: Callable[[Received], None]) -> None:
        """Call ``handler`` (from Zenoh's thread) with every verified message on ``pattern``."""

        # One replay window per subscription: two subscriptions of one process that match
        # the same key expression each see every message once.
        verifier = Verifier(self.keyring)
        lock = threading.Lock()
        self._verifiers.append(verifier)

        def on_sample(sample: Any) -> None:
            rx_ns = wall_ns()
            key = str(sample.key_expr)
            # Sizes first: an oversize flood costs a length, never a copy or a hash.
            if len(sample.payload) > MAX_PAYLOAD:
                with lock:
                    verifier.count(key, Verdict.OVERSIZE)
                return
            raw_att = sample.attachment
            if raw_att is None or len(raw_att) > MAX_ATTACHMENT:
                with lock:
                    verifier.count(key, Verdict.FORGED)
                return
            data = sample.payload.to_bytes()
            att = raw_att.to_bytes()
            vehicle, topic = keys.parse(key)
            with lock:
                verdict, _ = verifier.check(key, data, att, rx_ns)
                if verdict is not Verdict.OK:
                    verifier.count(key, verdict)
                    return
            name = keys.MSGTYPE.get(topic)
            try:
                if name is None:
                    raise InputError(f"{key}: not a platoonlab topic")
                msg = msgs.decode(data, name)
            except InputError:
                with lock:
                    verifier.count(key, Verdict.MALFORMED)
                return
            with lock:
                verifier.count(key, Verdict.OK)
            if self.record is not None:
                self.record(keys.bag_topic(key), msgs.msgtype(name), data, rx_ns)
            handler(Received(key, vehicle, topic, msg, data, rx_ns, att))

        self._subscribers.append(self._session.declare_subscriber(pattern, on_sample))

    def sender_counts(self) -> dict[str, dict[str, int]]:
        """Verdicts so far per sender: ``{"vehicle/1": {"ok": n, "forged": n, ...}}``."""
        out: dict[str, dict[str, int]] = {}
        for verifier in self._verifiers:
            for sender, per in list(verifier.counts.items()):
                row = out.setdefault(sender, {v.value: 0 for v in Verdict})
                for verdict, n in list(per.items()):
                    row[verdict.value] += n
        return out

    def dropped(self) -> dict[str, int]:
        """Messages dropped so far: ``{"forged": n, "replayed": n, "malformed": n}``
        (oversize ones count as forged: they were never verified)."""
        out = {"forged": 0, "replayed": 0, "malformed": 0}
        for row in self.sender_counts().values():
            out["forged"] += row["forged"] + row["oversize"]
            out["replayed"] += row["replayed"]
            out["malformed"] += row["malformed"]
        return out
