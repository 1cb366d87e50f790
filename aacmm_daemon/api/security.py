"""Who may change things (how much they may send is `request_bodies`).

Reads are open (measuring software polls them); every write needs the bearer token when one
is configured. Missing credentials get 401 with a `WWW-Authenticate` challenge, wrong ones
403. Tokens are compared as SHA-256 digests with `hmac.compare_digest`, so neither the content
nor the length of the token leaks through timing.
"""

from __future__ import annotations

import hashlib
import hmac
import ipaddress
import socket
from dataclasses import dataclass

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from aacmm_daemon.api.problems import send_problem
from aacmm_daemon.api.request_bodies import DEFAULT_MAX_BODY_BYTES, WRITE_METHODS

REALM = 'Bearer realm="aacmm-daemon"'


@dataclass(frozen=True)
class SecurityPolicy:
    """The daemon's write and browser rules (see `browser_guard` for hosts and origins)."""

    api_token: str | None = None
    cors_origins: tuple[str, ...] = ()
    max_body_bytes: int = DEFAULT_MAX_BODY_BYTES
    listen_host: str = "127.0.0.1"
    allowed_hosts: tuple[str, ...] = ()
    allowed_origins: tuple[str, ...] = ()


def _digest(token: str) -> bytes:
    return hashlib.sha256(token.encode()).digest()


class WriteAuthorization:
    """Pure ASGI: checks the bearer token on write methods before any route code runs."""

    def __init__(self, app: ASGIApp, token: str) -> None:
        self.app = app
        self._digest = _digest(token)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http" and scope["method"] in WRITE_METHODS:
            header = Headers(scope=scope).get("authorization")
            if header is None:
                await send_problem(
                    send,
                    401,
                    "this daemon requires 'Authorization: Bearer <token>' on every write",
                    kind="unauthorized",
                    headers={"WWW-Authenticate": REALM},
                )
                return
            scheme, _, credential = header.partition(" ")
            if scheme.lower() != "bearer" or not credential.strip():
                await send_problem(
                    send,
                    401,
                    "the Authorization header must be 'Bearer <token>'",
                    kind="unauthorized",
                    headers={"WWW-Authenticate": f'{REALM}, error="invalid_request"'},
                )
                return
            if not hmac.compare_digest(_digest(credential.strip()), self._digest):
                await send_problem(
                    send, 403, "the bearer token is not the one configured", kind="forbidden"
                )
                return
        await self.app(scope, receive, send)


def is_loopback_host(host: str) -> bool:
    """True when every address `host` names is a loopback address (127.0.0.0/8, ::1)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        pass
    try:
        infos = socket.getaddrinfo(host, None)
    except OSError:
        return False
    addresses = {info[4][0] for info in infos}
    return bool(addresses) and all(ipaddress.ip_address(a).is_loopback for a in addresses)
