"""What a web browser may do to the daemon: the Host and Origin checks.

A page the technician opens on the shop-floor PC can send requests to 127.0.0.1 (CSRF) or
have its own host name resolve to it (DNS rebinding). Neither needs the API token's absence
to do harm on reads, and on a daemon without a token it can change the active parameter set.
So every request, WebSocket and Server-Sent Events included, must name one of the daemon's own
hosts in `Host` (otherwise 421 Misdirected Request), and any `Origin` it carries must be the
daemon's own origin or a configured one (otherwise 403). Scripts and measuring software send
no `Origin` and are unaffected; a write a browser marks `Sec-Fetch-Site: cross-site` without
an `Origin` is refused too.
"""

from __future__ import annotations

import ipaddress
import json
import logging
from collections.abc import Iterable
from dataclasses import dataclass

from starlette.datastructures import Headers
from starlette.types import ASGIApp, Receive, Scope, Send

from aacmm_daemon.api.problems import problem_body, send_problem
from aacmm_daemon.api.request_bodies import WRITE_METHODS

log = logging.getLogger(__name__)

LOOPBACK_HOSTS = ("localhost", "127.0.0.1", "[::1]")
DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}
ANY = "*"

Authority = tuple[str, int | None]


def split_authority(value: str) -> Authority | None:
    """`host[:port]` (IPv6 in brackets) as (lower-case host, port or None); None if malformed."""
    text = value.strip().lower()
    if not text or any(c in text for c in "/@?# \t"):
        return None
    if text.startswith("["):
        end = text.find("]")
        if end < 0:
            return None
        host, rest = text[: end + 1], text[end + 1 :]
    else:
        host, sep, port = text.rpartition(":")
        if not sep:
            host, rest = text, ""
        elif ":" in host:
            return None
        else:
            rest = ":" + port
    if rest and (not rest.startswith(":") or not rest[1:].isdigit() or int(rest[1:]) > 65535):
        return None
    host = host.rstrip(".")
    if not host:
        return None
    return host, int(rest[1:]) if rest else None


def host_name(host: str) -> str:
    """A listen address as it appears in a Host header (IPv6 literals in brackets)."""
    try:
        address = ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        return host.lower()
    return f"[{address.compressed}]" if address.version == 6 else address.compressed


def _literal(host: str) -> ipaddress.IPv4Address | ipaddress.IPv6Address | None:
    try:
        return ipaddress.ip_address(host.strip("[]"))
    except ValueError:
        return None


@dataclass(frozen=True)
class OriginPolicy:
    """Which hosts the daemon answers to and which browser origins may use it.

    `hosts` are `name` (any port) or `name:port` entries, "*" for any; the loopback names and
    the listen address are always in. A Host naming the IP address the client connected to is
    accepted too (DNS rebinding needs a name). `origins` are `scheme://host[:port]` beside the
    daemon's own origin (the one its Host names); "*" allows every origin.
    """

    hosts: frozenset[Authority]
    any_host: bool
    origins: frozenset[tuple[str, str, int]]
    any_origin: bool

    @classmethod
    def build(
        cls, listen_host: str, hosts: Iterable[str] = (), origins: Iterable[str] = ()
    ) -> OriginPolicy:
        names = [*LOOPBACK_HOSTS, host_name(listen_host), *hosts]
        parsed = {split_authority(name) for name in names if name != ANY}
        allowed_origins = {parse_origin(origin) for origin in origins if origin != ANY}
        return cls(
            hosts=frozenset(p for p in parsed if p is not None),
            any_host=ANY in hosts,
            origins=frozenset(o for o in allowed_origins if o is not None),
            any_origin=ANY in origins,
        )

    def host_allowed(self, host: str, local_ip: str | None) -> bool:
        if self.any_host:
            return True
        authority = split_authority(host)
        if authority is None:
            return False
        name, port = authority
        if (name, None) in self.hosts or (name, port) in self.hosts:
            return True
        literal = _literal(name)
        return literal is not None and local_ip is not None and literal == _literal(local_ip)

    def origin_allowed(self, origin: str, scheme: str, host: str | None) -> bool:
        """Whether `origin` is configured, or is the daemon's own origin as this request's
        `Host` (already checked) and scheme name it."""
        if self.any_origin:
            return True
        parsed = parse_origin(origin)
        if parsed is None:
            return False
        if parsed in self.origins:
            return True
        own = None if host is None else parse_origin(f"{_http(scheme)}://{host}")
        return own is not None and own == parsed


def _http(scheme: str) -> str:
    return {"ws": "http", "wss": "https"}.get(scheme, scheme)


def parse_origin(origin: str) -> tuple[str, str, int] | None:
    """(scheme, host, effective port) of a serialised origin; None for 'null' or garbage."""
    scheme, sep, rest = origin.strip().lower().partition("://")
    if not sep or scheme not in DEFAULT_PORTS:
        return None
    authority = split_authority(rest)
    if authority is None:
        return None
    name, port = authority
    return _http(scheme), host_name(name), port if port is not None else DEFAULT_PORTS[scheme]


class BrowserGuard:
    """Pure ASGI, outermost: the Host check on every request and the Origin check on every
    request that carries one (writes, WebSocket and SSE upgrades above all)."""

    def __init__(self, app: ASGIApp, policy: OriginPolicy) -> None:
        self.app = app
        self.policy = policy
        self.refused = {"host": 0, "origin": 0}

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        refusal = self._refusal(scope)
        if refusal is None:
            await self.app(scope, receive, send)
            return
        status, kind, detail = refusal
        self.refused["host" if status == 421 else "origin"] += 1
        log.info("refused %s %s: %s", scope.get("method", "WEBSOCKET"), scope["path"], detail)
        if scope["type"] == "http":
            await send_problem(send, status, detail, kind=kind, instance=scope["path"])
        else:
            await _deny_websocket(scope, receive, send, status, kind, detail)

    def _refusal(self, scope: Scope) -> tuple[int, str, str] | None:
        headers = Headers(scope=scope)
        host = headers.get("host")
        server = scope.get("server")
        local_ip = None if server is None else str(server[0])
        if host is not None and not self.policy.host_allowed(host, local_ip):
            return (
                421,
                "misdirected-host",
                f"this daemon does not answer to the host {host!r}: add it to allowed_hosts "
                "(AACMM_ALLOWED_HOSTS) if it is one of this machine's names",
            )
        origin = headers.get("origin")
        if origin is not None:
            if not self.policy.origin_allowed(origin, scope.get("scheme", "http"), host):
                return (
                    403,
                    "cross-origin",
                    f"requests from the web origin {origin!r} are refused: add it to "
                    "allowed_origins or cors_origins if that web application may use the arm",
                )
            return None
        cross_site = headers.get("sec-fetch-site") == "cross-site"
        if cross_site and (scope["type"] == "websocket" or scope["method"] in WRITE_METHODS):
            return 403, "cross-origin", "a cross-site browser request without an Origin"
        return None


async def _deny_websocket(
    scope: Scope, receive: Receive, send: Send, status: int, kind: str, detail: str
) -> None:
    """Refuse the handshake with the problem as an HTTP response where the server can send
    one, else with the bare 403 of a close before accepting."""
    message = await receive()
    if message["type"] != "websocket.connect":
        return
    if "websocket.http.response" in scope.get("extensions", {}):
        body = json.dumps(problem_body(status, detail, kind=kind, instance=scope["path"]))
        headers = [(b"content-type", b"application/problem+json")]
        await send({"type": "websocket.http.response.start", "status": status, "headers": headers})
        await send({"type": "websocket.http.response.body", "body": body.encode()})
    else:
        await send({"type": "websocket.close", "code": 1008})
