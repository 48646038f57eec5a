"""Who may use the GCS page: a per-launch access token, and the Host and Origin it is served as.

Every :class:`~platoonlab.gcs.server.GcsServer` draws a fresh :attr:`Access.token`
(``secrets.token_urlsafe(32)``: 256 random bits) and prints the page's address with it,
``http://127.0.0.1:8765/#token=...`` (as Jupyter prints its ``?token=``). The token is in
the URL *fragment*, which the browser never sends to the server: the page's script reads it,
keeps it in ``sessionStorage`` (per tab and per origin, port included) and removes it from
the address bar. The page then presents it

- on every HTTP request to ``/api/...`` in the ``X-GCS-Token`` header. A custom header
  cannot be set by a cross-site form or a ``no-cors`` fetch without a CORS preflight, which
  this server never grants, so it is also the CSRF token;
- on the WebSocket as the subprotocol ``platoonlab.token.<token>`` next to
  ``platoonlab.gcs`` (the one the server selects). Browsers cannot set headers on a
  WebSocket; a subprotocol is checked before the connection is accepted (an unauthenticated
  client costs nothing and never counts against the client cap), it never appears in a URL,
  so not in access logs, history or ``Referer``, and a cookie would be sent to every other
  server on the same host whatever its port. Non-browser clients may send ``X-GCS-Token``.

A token is compared in constant time. Independently of it, every request must name this
server in ``Host`` (a DNS-rebinding page reaches 127.0.0.1 under its own name, which is
refused), and a request with an ``Origin`` must come from this server's own origin.
"""

from __future__ import annotations

import hmac
import ipaddress
import secrets
import socket
from collections.abc import Iterable
from dataclasses import dataclass, field

TOKEN_HEADER = "x-gcs-token"
PROTOCOL = "platoonlab.gcs"
"""The WebSocket subprotocol the server selects."""
TOKEN_PROTOCOL = "platoonlab.token."
"""Prefix of the WebSocket subprotocol that carries the token."""
LOOPBACK_NAMES = frozenset({"127.0.0.1", "localhost", "[::1]"})


def new_token() -> str:
    """A fresh access token: 32 random bytes, URL-safe base64 (``[A-Za-z0-9_-]``, 43 chars)."""
    return secrets.token_urlsafe(32)


def _bracket(host: str) -> str:
    return f"[{host}]" if ":" in host and not host.startswith("[") else host


def names_for(bind: str) -> frozenset[str]:
    """The host names under which a server bound to ``bind`` may be addressed.

    The bind address itself; the loopback names for a loopback address; for a wildcard
    address (``0.0.0.0``, ``::``) also the machine's name and its addresses.
    """
    host = bind.strip().lower()
    names = {_bracket(host)}
    try:
        ip = ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        if host == "localhost":
            names |= LOOPBACK_NAMES
        return frozenset(names)
    if ip.is_loopback:
        names |= LOOPBACK_NAMES
    if ip.is_unspecified:
        names |= LOOPBACK_NAMES
        machine = {socket.gethostname().lower(), socket.getfqdn().lower()}
        names |= machine
        for name in machine:
            try:
                infos = socket.getaddrinfo(name, None)
            except OSError:
                continue
            names |= {_bracket(str(info[4][0]).lower()) for info in infos}
    return frozenset(names)


@dataclass
class Access:
    """The token and the ``host:port`` names of one GCS server (``port`` set once bound)."""

    names: frozenset[str]
    port: int
    token: str = field(default_factory=new_token, repr=False)

    @classmethod
    def for_bind(
        cls, host: str, port: int, token: str | None = None, extra: Iterable[str] = ()
    ) -> Access:
        names = names_for(host) | {_bracket(n.strip().lower()) for n in extra}
        return cls(names, port, token or new_token())

    def host_ok(self, host: str | None) -> bool:
        """True when a ``Host`` header value names this server (name and port)."""
        if not host:
            return False
        value = host.strip().lower()
        if value.startswith("["):  # [IPv6]:port
            end = value.find("]") + 1
            name, rest = value[:end], value[end:]
            if end == 0 or (rest and not rest.startswith(":")):
                return False
            port = rest[1:] or "80"
        else:
            name, sep, port = value.partition(":")
            port = port if sep else "80"
        return name in self.names and port == str(self.port)

    def origin_ok(self, origin: str | None) -> bool:
        """True for no ``Origin`` at all (not a browser) or this server's own origin."""
        if origin is None:
            return True
        scheme, sep, rest = origin.strip().lower().partition("://")
        return bool(sep) and scheme == "http" and "/" not in rest and self.host_ok(rest)

    def token_ok(self, presented: str | None) -> bool:
        """Constant-time comparison with the token."""
        if not presented:
            return False
        return hmac.compare_digest(presented.encode(), self.token.encode())

    def token_of_protocols(self, offered: Iterable[str]) -> str | None:
        """The token among the offered WebSocket subprotocols, if any."""
        for proto in offered:
            if proto.startswith(TOKEN_PROTOCOL):
                return proto[len(TOKEN_PROTOCOL) :]
        return None
