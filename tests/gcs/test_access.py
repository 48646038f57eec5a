"""Host, Origin and token checks, and the JSON depth limit, as pure functions."""

from __future__ import annotations

import pytest

from platoonlab.errors import InputError
from platoonlab.gcs import body
from platoonlab.gcs.access import Access, names_for, new_token


@pytest.fixture
def access() -> Access:
    return Access.for_bind("127.0.0.1", 8765)


@pytest.mark.parametrize(
    ("host", "ok"),
    [
        ("127.0.0.1:8765", True),
        ("localhost:8765", True),
        ("LOCALHOST:8765", True),
        ("[::1]:8765", True),
        ("127.0.0.1:8766", False),  # another port of this machine
        ("127.0.0.1", False),  # port 80
        ("evil.example:8765", False),  # DNS rebinding: the attacker's name for 127.0.0.1
        ("127.0.0.1.evil.example:8765", False),
        ("[::1", False),
        ("[::1]x:8765", False),
        ("", False),
        (None, False),
    ],
)
def test_host_must_name_this_server(access: Access, host: str | None, ok: bool) -> None:
    assert access.host_ok(host) is ok


@pytest.mark.parametrize(
    ("origin", "ok"),
    [
        (None, True),  # not a browser: the token decides
        ("http://127.0.0.1:8765", True),
        ("http://localhost:8765", True),
        ("http://evil.example", False),
        ("http://evil.example:8765", False),
        ("https://127.0.0.1:8765", False),  # not what this server serves
        ("null", False),  # sandboxed frames, file:// pages
        ("http://127.0.0.1:8765/path", False),
    ],
)
def test_origin_must_be_this_server(access: Access, origin: str | None, ok: bool) -> None:
    assert access.origin_ok(origin) is ok


def test_the_token_is_random_long_and_compared_exactly(access: Access) -> None:
    tokens = {new_token() for _ in range(100)}
    assert len(tokens) == 100
    assert all(len(t) == 43 for t in tokens)  # 32 bytes, URL-safe base64
    assert access.token_ok(access.token)
    assert not access.token_ok(access.token[:-1])
    assert not access.token_ok(access.token + "x")
    assert not access.token_ok("")
    assert not access.token_ok(None)
    assert Access.for_bind("127.0.0.1", 8765).token != access.token
    offered = ["platoonlab.gcs", f"platoonlab.token.{access.token}"]
    assert access.token_of_protocols(offered) == access.token
    assert access.token_of_protocols(["platoonlab.gcs"]) is None


def test_a_wildcard_bind_accepts_the_loopback_names_and_a_named_bind_its_name() -> None:
    assert {"127.0.0.1", "localhost", "[::1]", "0.0.0.0"} <= names_for("0.0.0.0")
    assert names_for("192.0.2.7") == {"192.0.2.7"}
    assert names_for("gcs.lab") == {"gcs.lab"}
    assert "[::1]" in names_for("::1")


def test_depth_counts_brackets_outside_strings_only() -> None:
    assert body.depth(b'{"command": "estop"}') == 1
    assert body.depth(b'{"gains": {"kp": 0.1}}') == 2
    assert body.depth(b'{"command": "[[[[[[[[[[{{{{{{"}') == 1
    assert body.depth(b'{"command": "\\"[[[[[[[[[[[[["}') == 1  # escaped quote
    assert body.depth(b"[" * 100_000) == 100_000


def test_a_deep_document_is_refused_before_the_parser_recurses() -> None:
    assert body.loads(b'{"gains": {"kp": [1]}}') == {"gains": {"kp": [1]}}
    deep = b"[" * 100_000 + b"]" * 100_000
    with pytest.raises(InputError, match=r"^command: JSON nested deeper than 8 levels$"):
        body.loads(deep)
    with pytest.raises(InputError, match=r"^command: body is not JSON$"):
        body.loads(b"{")
