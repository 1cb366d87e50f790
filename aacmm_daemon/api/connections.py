"""The HTTP server's connection gate: how many connections, from whom, and for how long idle.

uvicorn closes a keep-alive connection idle after a response, and `limit_concurrency` answers
503 to requests over a limit, but a TCP connection that never sends a request stays open
forever and holds a file descriptor: about a thousand of them exhaust the default `nofile`
limit, after which neither `/healthz` nor the arm's serial port nor SQLite can open a file.
The gate wraps uvicorn's own protocol classes (whichever parser is in use) and, at accept:

- counts every open connection, WebSocket streams included, in total and per client address;
- at a limit, closes the longest-idle connection (one that never sent a request first, then an
  idle keep-alive one) to make room, or refuses the new one when all are busy;
- closes a connection that has not sent a complete request head within `header_timeout_s`.

The limit is kept below the process's file-descriptor limit with a reserve (the arm's port,
the store's three files, the pty, logging), and a burst of refusals or of EMFILE from accept
is logged once, with counts, not once per connection.
"""

from __future__ import annotations

import asyncio
import errno
import logging
import resource
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

log = logging.getLogger(__name__)

FD_RESERVE = 64
"""Descriptors kept free of HTTP connections: serial port, SQLite (db, -wal, -shm), pty,
epoll, self-pipe, log files, the listening socket, imported shared objects."""
BURST_LOG_S = 10.0
OUT_OF_DESCRIPTORS = frozenset({errno.EMFILE, errno.ENFILE, errno.ENOBUFS, errno.ENOMEM})


def descriptor_budget(wanted: int, reserve: int = FD_RESERVE) -> int:
    """Raise the soft `nofile` limit to the hard one, and the connections that fit under it."""
    soft, hard = resource.getrlimit(resource.RLIMIT_NOFILE)
    if hard != resource.RLIM_INFINITY and soft < hard:
        try:
            resource.setrlimit(resource.RLIMIT_NOFILE, (hard, hard))
            soft = hard
        except (OSError, ValueError):
            pass
    if soft == resource.RLIM_INFINITY:
        return wanted
    return max(1, min(wanted, soft - reserve))


@dataclass
class _Entry:
    protocol: Any
    client: str
    upgraded: bool = False

    def idle(self) -> int | None:
        """0: never sent a request, 1: idle keep-alive, None: busy (request or stream)."""
        if self.upgraded:
            return None
        cycle = getattr(self.protocol, "cycle", None)
        if cycle is None:
            return 0
        return 1 if cycle.response_complete else None


class ConnectionGate:
    """Admission and idle policy shared by every connection of one server."""

    def __init__(
        self,
        max_connections: int,
        max_per_client: int,
        header_timeout_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.max_connections = max_connections
        self.max_per_client = max_per_client
        self.header_timeout_s = header_timeout_s
        self._clock = clock
        self._open: dict[object, _Entry] = {}  # insertion order: accept order
        self._per_client: Counter[str] = Counter()
        self.refused = 0
        self.evicted = 0
        self.header_timeouts = 0
        self.descriptor_errors = 0
        self._burst_started: float | None = None
        self._burst_counts = Counter[str]()

    def stats(self) -> dict[str, int]:
        return {
            "open_connections": len(self._open),
            "max_connections": self.max_connections,
            "refused_connections": self.refused,
            "evicted_connections": self.evicted,
            "header_timeouts": self.header_timeouts,
            "descriptor_errors": self.descriptor_errors,
        }

    def admit(self, transport: asyncio.BaseTransport, protocol: Any) -> bool:
        """Register a new connection, making room if needed; False: it must be refused."""
        peer = transport.get_extra_info("peername")
        client = str(peer[0]) if isinstance(peer, tuple) and peer else ""
        if len(self._open) >= self.max_connections and not self._evict(None):
            return self._refuse("connections")
        if self._per_client[client] >= self.max_per_client and not self._evict(client):
            return self._refuse("connections per client")
        self._open[transport] = _Entry(protocol, client)
        self._per_client[client] += 1
        return True

    def upgraded(self, transport: asyncio.BaseTransport) -> None:
        """The connection became a WebSocket: never idle, never evicted."""
        entry = self._open.get(transport)
        if entry is not None:
            entry.upgraded = True

    def release(self, transport: asyncio.BaseTransport) -> None:
        entry = self._open.pop(transport, None)
        if entry is not None:
            self._per_client[entry.client] -= 1
            if self._per_client[entry.client] <= 0:
                del self._per_client[entry.client]

    def header_timeout(self, transport: asyncio.BaseTransport) -> None:
        self.header_timeouts += 1
        self._burst("closed silent")
        transport.close()

    def descriptor_error(self) -> None:
        self.descriptor_errors += 1
        self._burst("out of file descriptors at accept")

    def _evict(self, client: str | None) -> bool:
        """Close the longest-idle connection (of `client`, when given); False if none is."""
        victim: Any = None
        for transport, entry in self._open.items():
            if client is not None and entry.client != client:
                continue
            idle = entry.idle()
            if idle == 0:
                victim = transport
                break
            if idle == 1 and victim is None:
                victim = transport
        if victim is None:
            return False
        self.evicted += 1
        self._burst("closed idle to make room")
        self.release(victim)
        victim.abort()
        return True

    def _refuse(self, limit: str) -> bool:
        self.refused += 1
        self._burst(f"refused over the limit of {limit}")
        return False

    def _burst(self, what: str) -> None:
        """One warning at the start of a burst, one summary when the next starts."""
        now = self._clock()
        if self._burst_started is None or now - self._burst_started > BURST_LOG_S:
            if self._burst_counts:
                summary = ", ".join(f"{n} {kind}" for kind, n in self._burst_counts.items())
                log.warning("connections in the last burst: %s", summary)
            self._burst_counts.clear()
            self._burst_started = now
            log.warning(
                "HTTP connections: %s (%d open, limit %d; further ones are counted in "
                "/metrics and summarised)",
                what,
                len(self._open),
                self.max_connections,
            )
        self._burst_counts[what] += 1


def guarded_protocols(gate: ConnectionGate, http: type, ws: type | None) -> tuple[type, Any]:
    """Subclasses of uvicorn's HTTP and WebSocket protocol classes that go through `gate`."""

    class GuardedHTTP(http):  # type: ignore[misc, valid-type]
        _admitted = False
        _timer: asyncio.TimerHandle | None = None

        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            if not gate.admit(transport, self):
                transport.abort()
                return
            self._admitted = True
            super().connection_made(transport)
            self._timer = asyncio.get_running_loop().call_later(
                gate.header_timeout_s, self._head_timeout, transport
            )

        def handle_websocket_upgrade(self) -> None:
            """A stream is busy, not silent: its connection is never timed out."""
            if self._timer is not None:
                self._timer.cancel()
            super().handle_websocket_upgrade()

        def _head_timeout(self, transport: asyncio.Transport) -> None:
            if self.cycle is None and not transport.is_closing():
                gate.header_timeout(transport)

        def connection_lost(self, exc: Exception | None) -> None:
            if not self._admitted:
                return
            if self._timer is not None:
                self._timer.cancel()
            gate.release(self.transport)
            super().connection_lost(exc)

    if ws is None:
        return GuardedHTTP, None

    class GuardedWebSocket(ws):  # type: ignore[misc, valid-type]
        def connection_made(self, transport: asyncio.Transport) -> None:  # type: ignore[override]
            gate.upgraded(transport)
            super().connection_made(transport)

        def connection_lost(self, exc: Exception | None) -> None:
            gate.release(self.transport)
            super().connection_lost(exc)

    return GuardedHTTP, GuardedWebSocket


def exception_handler(gate: ConnectionGate) -> Callable[[asyncio.AbstractEventLoop, dict], None]:
    """The loop's handler: running out of descriptors at accept is counted and logged once a
    burst (the loop retries the accept by itself); everything else goes to the default."""

    def handle(loop: asyncio.AbstractEventLoop, context: dict[str, Any]) -> None:
        exc = context.get("exception")
        if isinstance(exc, OSError) and exc.errno in OUT_OF_DESCRIPTORS:
            gate.descriptor_error()
            return
        loop.default_exception_handler(context)

    return handle
