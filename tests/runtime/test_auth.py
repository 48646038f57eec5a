"""HMAC-SHA256 attachments (RFC 2104 / FIPS 198-1): forged, replayed, rebound messages fail."""

from __future__ import annotations

import hashlib
import hmac
import struct

import pytest

from platoonlab.errors import ConfigError
from platoonlab.runtime.auth import Verdict, Verifier, attachment, resolve_key

KEY = b"k" * 32
KE = "platoon/p/vehicle/1/state"


def test_attachment_is_seq_then_hmac_sha256_of_key_expr_seq_payload() -> None:
    att = attachment(KEY, KE, 5, b"payload")
    expected = hmac.new(
        KEY, KE.encode() + b"\0" + struct.pack(">Q", 5) + b"payload", hashlib.sha256
    ).digest()
    assert att == struct.pack(">Q", 5) + expected


def test_valid_messages_in_order_pass() -> None:
    v = Verifier(KEY)
    assert [v.check(KE, b"m", attachment(KEY, KE, s, b"m")) for s in (1, 2, 5)] == [Verdict.OK] * 3


@pytest.mark.parametrize(
    ("key_expr", "payload", "att"),
    [
        (KE, b"m", attachment(b"x" * 32, KE, 1, b"m")),  # wrong key
        (KE, b"tampered", attachment(KEY, KE, 1, b"m")),  # payload changed
        ("platoon/p/vehicle/2/state", b"m", attachment(KEY, KE, 1, b"m")),  # other sender
        (KE, b"m", None),  # no attachment
        (KE, b"m", b"short"),
    ],
)
def test_forgeries_are_rejected(key_expr: str, payload: bytes, att: bytes | None) -> None:
    v = Verifier(KEY)
    assert v.check(key_expr, payload, att) is Verdict.FORGED
    assert v.counts[Verdict.FORGED] == 1


def test_replays_and_old_sequence_numbers_are_rejected() -> None:
    v = Verifier(KEY)
    att = attachment(KEY, KE, 10, b"m")
    assert v.check(KE, b"m", att) is Verdict.OK
    assert v.check(KE, b"m", att) is Verdict.REPLAYED
    assert v.check(KE, b"n", attachment(KEY, KE, 9, b"n")) is Verdict.REPLAYED
    assert v.counts[Verdict.REPLAYED] == 2


def test_key_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PL_TEST_KEY", "s" * 20)
    assert resolve_key(None, "PL_TEST_KEY") == b"s" * 20
    monkeypatch.delenv("PL_TEST_KEY")
    with pytest.raises(ConfigError, match=r"runtime\.key"):
        resolve_key(None, "PL_TEST_KEY")
