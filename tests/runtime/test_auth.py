"""Per-sender keys and truncated HMAC-SHA256 tags (RFC 2104, NIST SP 800-107): forged,
rebound and impersonated messages fail; a vehicle's keyring cannot pose as anyone else."""

from __future__ import annotations

import hashlib
import hmac
import json

import pytest

from platoonlab.errors import ConfigError
from platoonlab.runtime import keys
from platoonlab.runtime.auth import (
    HEADER,
    MAX_PAYLOAD,
    TAG_SIZE,
    AuthError,
    Keyring,
    Verdict,
    Verifier,
    attachment,
    link_key,
    resolve_key,
    resolve_keyring,
    sender_key,
)

SECRET = b"s" * 32
N = 4
STATE1 = keys.vehicle("p", 1, "state")
STATE2 = keys.vehicle("p", 2, "state")
COMMAND = keys.gcs_command("p")
NOW = 10**18


def sign(ring: Keyring, key_expr: str, payload: bytes, seq: int = 1) -> bytes:
    return ring.sign(key_expr, payload, boot=7, seq=seq, stamp_ns=NOW)


def test_keys_are_hmac_sha256_derivations_of_the_secret() -> None:
    s1 = hmac.new(SECRET, b"platoonlab/sender/vehicle/1", hashlib.sha256).digest()
    assert sender_key(SECRET, "vehicle/1") == s1
    assert link_key(s1, "gcs") == hmac.new(s1, b"platoonlab/to/gcs", hashlib.sha256).digest()


def test_tag_layout_gcs_first_then_every_vehicle() -> None:
    att = attachment(
        sender_key(SECRET, "vehicle/1"), STATE1, b"m", boot=7, seq=3, stamp_ns=NOW, vehicles=N
    )
    assert len(att) == HEADER.size + (1 + N) * TAG_SIZE
    assert HEADER.unpack_from(att) == (2, 7, 3, NOW, 1 + N)
    header = att[: HEADER.size]
    k = link_key(sender_key(SECRET, "vehicle/1"), "vehicle/3")
    msg = header + STATE1.encode() + b"\0" + hashlib.sha256(b"m").digest()
    tag3 = hmac.new(k, msg, hashlib.sha256).digest()[:TAG_SIZE]
    assert att[HEADER.size + 4 * TAG_SIZE :] == tag3  # slot of vehicle 3 is 1 + 3


@pytest.mark.parametrize("receiver", ["gcs", "vehicle/0", "vehicle/2", "vehicle/3"])
def test_every_receiver_checks_a_vehicle_message(receiver: str) -> None:
    att = sign(Keyring.of(SECRET, "vehicle/1", N), STATE1, b"m")
    assert Keyring.of(SECRET, receiver, N).check(STATE1, b"m", att)[0] is Verdict.OK
    assert Keyring.trusted(SECRET, N).check(STATE1, b"m", att)[0] is Verdict.OK


def test_a_vehicle_keyring_cannot_sign_for_the_gcs_or_another_vehicle() -> None:
    ring = Keyring.of(SECRET, "vehicle/2", N)
    with pytest.raises(AuthError, match="may not send"):
        sign(ring, COMMAND, b"estop")
    with pytest.raises(AuthError, match="may not send"):
        sign(ring, STATE1, b"m")


@pytest.mark.parametrize(
    ("key_expr", "sender"),
    [(COMMAND, "vehicle/2"), (STATE1, "vehicle/2"), (COMMAND, "vehicle/0")],
)
def test_a_vehicle_key_posing_as_someone_else_is_forged_everywhere(
    key_expr: str, sender: str
) -> None:
    # The attacker signs with its own sender key as if it were the GCS's or vehicle 1's.
    att = attachment(
        sender_key(SECRET, sender), key_expr, b"m", boot=1, seq=1, stamp_ns=NOW, vehicles=N
    )
    for receiver in ("gcs", "vehicle/0", "vehicle/1", "vehicle/3"):
        verdict, _ = Keyring.of(SECRET, receiver, N).check(key_expr, b"m", att)
        assert verdict is Verdict.FORGED, receiver


def test_a_vehicle_cannot_forge_the_gcs_even_for_itself_to_others() -> None:
    # Vehicle 2 knows K_{gcs->vehicle/2}: it can fill its own slot, not vehicle 3's.
    ring2 = Keyring.of(SECRET, "vehicle/2", N)
    att = bytearray(attachment(b"x" * 32, COMMAND, b"c", boot=1, seq=1, stamp_ns=NOW, vehicles=N))
    header = bytes(att[: HEADER.size])
    msg = header + COMMAND.encode() + b"\0" + hashlib.sha256(b"c").digest()
    own = hmac.new(ring2.recv["gcs"], msg, hashlib.sha256).digest()[:TAG_SIZE]
    att[HEADER.size + 3 * TAG_SIZE : HEADER.size + 4 * TAG_SIZE] = own
    assert ring2.check(COMMAND, b"c", bytes(att))[0] is Verdict.OK  # fools only itself
    ring3 = Keyring.of(SECRET, "vehicle/3", N)
    assert ring3.check(COMMAND, b"c", bytes(att))[0] is Verdict.FORGED


@pytest.mark.parametrize(
    ("key_expr", "payload", "att"),
    [
        (STATE1, b"m", sign(Keyring.trusted(b"x" * 32, N), STATE1, b"m")),  # wrong secret
        (STATE1, b"tampered", sign(Keyring.trusted(SECRET, N), STATE1, b"m")),
        (STATE2, b"m", sign(Keyring.trusted(SECRET, N), STATE1, b"m")),  # rebound
        (STATE1, b"m", None),
        (STATE1, b"m", b"short"),
        (STATE1, b"m", sign(Keyring.trusted(SECRET, N), STATE1, b"m")[:-1]),
        ("elsewhere/1", b"m", sign(Keyring.trusted(SECRET, N), STATE1, b"m")),
    ],
)
def test_forgeries_are_rejected(key_expr: str, payload: bytes, att: bytes | None) -> None:
    assert Keyring.of(SECRET, "vehicle/3", N).check(key_expr, payload, att)[0] is Verdict.FORGED


def test_oversize_payloads_are_refused_before_hashing() -> None:
    assert Keyring.precheck(MAX_PAYLOAD + 1, None) is Verdict.OVERSIZE
    big = b"\0" * (MAX_PAYLOAD + 1)
    att = sign(Keyring.trusted(SECRET, N), STATE1, big)
    assert Keyring.trusted(SECRET, N).check(STATE1, big, att)[0] is Verdict.OVERSIZE


def test_verifier_counts_per_sender_and_refuses_replays() -> None:
    v = Verifier(Keyring.of(SECRET, "vehicle/3", N))
    ring1 = Keyring.of(SECRET, "vehicle/1", N)
    att = sign(ring1, STATE1, b"m", seq=5)
    assert v.check(STATE1, b"m", att, NOW)[0] is Verdict.OK
    assert v.check(STATE1, b"m", att, NOW + 1)[0] is Verdict.REPLAYED
    v.count(STATE1, Verdict.REPLAYED)
    assert v.counts["vehicle/1"][Verdict.REPLAYED] == 1


def test_keyring_hand_over_never_carries_the_secret() -> None:
    ring = Keyring.of(SECRET, "vehicle/2", N)
    text = ring.to_env()
    assert SECRET.hex() not in text
    assert SECRET.decode() not in text
    assert Keyring.from_env(text) == ring
    env = {"PLATOONLAB_KEYRING": text}
    assert resolve_keyring(None, "NONE", "vehicle/2", N, env) == ring
    with pytest.raises(AuthError, match="not of vehicle/1"):
        resolve_keyring(None, "NONE", "vehicle/1", N, env)
    with pytest.raises(AuthError, match="not a keyring"):
        Keyring.from_env(json.dumps({"principal": "x"}))


def test_key_from_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PL_TEST_KEY", "s" * 20)
    assert resolve_key(None, "PL_TEST_KEY") == b"s" * 20
    monkeypatch.delenv("PL_TEST_KEY")
    with pytest.raises(ConfigError, match=r"runtime\.key"):
        resolve_key(None, "PL_TEST_KEY")
