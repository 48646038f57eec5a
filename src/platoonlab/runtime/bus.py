"""The Zenoh bus: signed CDR messages out, verified and decoded messages in.

Every process opens one :class:`Bus` in a ``with`` block. :meth:`Bus.publish` encodes a
``platoonlab_msgs`` object, signs it (:mod:`~platoonlab.runtime.auth`) and hands the same
bytes to the recorder; :meth:`Bus.subscribe` verifies, decodes and timestamps what comes in
and calls the handler from Zenoh's thread. Forged, replayed and malformed messages are
counted (:meth:`Bus.dropped`) and dropped; they never reach a handler.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from platoonlab.errors import InputError
from platoonlab.io import msgs
from platoonlab.runtime import keys
from platoonlab.runtime.auth import Verdict, Verifier, attachment
from platoonlab.runtime.clock import wall_ns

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


def zenoh_config(
    listen: Sequence[str], connect: Sequence[str], multicast: bool = False
) -> zenoh.Config:
    """A peer configuration with explicit endpoints (multicast scouting off by default)."""
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("listen/endpoints", json.dumps(list(listen)))
    cfg.insert_json5("connect/endpoints", json.dumps(list(connect)))
    cfg.insert_json5("scouting/multicast/enabled", json.dumps(multicast))
    return cfg


class Bus:
    """A Zenoh session that signs, verifies, decodes and records ``platoonlab_msgs``."""

    def __init__(
        self,
        listen: Sequence[str],
        connect: Sequence[str],
        key: bytes,
        *,
        multicast: bool = False,
        record: Record | None = None,
    ) -> None:
        self._cfg = zenoh_config(listen, connect, multicast)
        self._key = key
        self.record = record
        self._verifiers: list[Verifier] = []
        self._session: Any = None
        self._publishers: dict[str, Any] = {}
        self._seq: dict[str, int] = {}
        self._subscribers: list[Any] = []
        # Sequence numbers start at the wall clock in µs, so that a restarted process is
        # never taken for a replay by receivers that saw its previous life.
        self._seq0 = wall_ns() // 1000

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

    def next_seq(self, key_expr: str) -> int:
        """The sequence number the next message on ``key_expr`` will carry."""
        return self._seq.get(key_expr, self._seq0) + 1

    def send(self, key_expr: str, name: str, **fields: Any) -> Any:
        """Build, sign, send and record a ``name`` message; ``seq`` and ``stamp_ns`` are set."""
        message = msgs.make(name, seq=self.next_seq(key_expr), stamp_ns=wall_ns(), **fields)
        self.publish(key_expr, message)
        return message

    def publish(self, key_expr: str, message: Any, *, stamp_ns: int | None = None) -> bytes:
        """Sign and send one message (its ``seq`` field must be :meth:`next_seq`)."""
        data = msgs.encode(message)
        self.publish_raw(key_expr, data, seq=int(message.seq))
        if self.record is not None:
            stamp = int(stamp_ns if stamp_ns is not None else message.stamp_ns)
            self.record(keys.bag_topic(key_expr), message.__msgtype__, data, stamp)
        return data

    def publish_raw(
        self, key_expr: str, data: bytes, *, seq: int, attached: bytes | None = None
    ) -> None:
        """Send bytes as they are (``attached`` overrides the signature: tests, attacks)."""
        pub = self._publishers.get(key_expr)
        if pub is None:
            pub = self._session.declare_publisher(key_expr)
            self._publishers[key_expr] = pub
        self._seq[key_expr] = max(seq, self._seq.get(key_expr, self._seq0))
        att = attached if attached is not None else attachment(self._key, key_expr, seq, data)
        pub.put(data, attachment=att)

    def subscribe(self, pattern: str, handler: Callable[[Received], None]) -> None:
        """Call ``handler`` (from Zenoh's thread) with every verified message on ``pattern``."""

        # One replay window per subscription: two subscriptions of one process that match
        # the same key expression each see every message once.
        verifier = Verifier(self._key)
        lock = threading.Lock()
        self._verifiers.append(verifier)

        def on_sample(sample: Any) -> None:
            rx_ns = wall_ns()
            key = str(sample.key_expr)
            data = sample.payload.to_bytes()
            att = sample.attachment.to_bytes() if sample.attachment is not None else None
            vehicle, topic = keys.parse(key)
            with lock:
                verdict, seq = verifier.verify(key, data, att)
                if verdict is not Verdict.OK:
                    verifier.reject(verdict)
                    return
            name = keys.MSGTYPE.get(topic)
            try:
                if name is None:
                    raise InputError(f"{key}: not a platoonlab topic")
                msg = msgs.decode(data, name)
            except InputError:
                with lock:
                    verifier.reject(Verdict.MALFORMED)
                return
            with lock:
                # Another thread may have accepted this seq meanwhile: check it again.
                if seq <= verifier.last.get(key, 0):
                    verifier.reject(Verdict.REPLAYED)
                    return
                verifier.accept(key, seq)
            if self.record is not None:
                self.record(keys.bag_topic(key), msgs.msgtype(name), data, rx_ns)
            handler(Received(key, vehicle, topic, msg, data, rx_ns))

        self._subscribers.append(self._session.declare_subscriber(pattern, on_sample))

    def dropped(self) -> dict[str, int]:
        """Messages dropped so far: ``{"forged": n, "replayed": n, "malformed": n}``."""
        out = {v.value: 0 for v in Verdict if v is not Verdict.OK}
        for verifier in self._verifiers:
            for verdict, n in list(verifier.counts.items()):
                if verdict is not Verdict.OK:
                    out[verdict.value] += n
        return out
