"""The I++ DME TCP server: one `ProtocolSession` per connection, fed by the point feed.

Each connection has one worker that handles, in arrival order, the client's lines (in a
thread, since a tool change writes to the store), its probe triggers and its position
reports, and writes the answers. Nothing here can hold up the arm: the feed only queues, a
client that stops reading is disconnected once its queue is full, and a client that goes away
mid-transaction takes only its own session with it.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import re
import time
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from aacmm_daemon.ippdme.arm import hit_of
from aacmm_daemon.ippdme.machine import Hit, Machine
from aacmm_daemon.ippdme.protocol import ProtocolSession
from aacmm_daemon.ippdme.syntax import MAX_LINE

if TYPE_CHECKING:
    from aacmm_daemon.driver import ButtonChange, Point, TriggerEvent

log = logging.getLogger(__name__)

DEFAULT_PORT = 1294
MAX_CLIENTS = 16
INBOX_ITEMS = 1024
WRITE_TIMEOUT_S = 10.0
KEY_NAMES = {1: "Done", 2: "Del"}
"""The arm's buttons as I++ keys (9.5.6): button 1 ends a feature, button 2 deletes the last
hit; any further button n is the soft key "Fn"."""


def key_name(button: int) -> str:
    return KEY_NAMES.get(button, f"F{button}")


Network = ipaddress.IPv4Network | ipaddress.IPv6Network

HTTP_REQUEST = re.compile(rb"[A-Z]+ \S* HTTP/\d")
"""A browser's request line. Any web page can make the browser POST a text/plain form to
127.0.0.1:1294, and a form body can be made to hold I++ lines; such a connection is closed at
its first line, before its body is read."""


def parse_allow(entries: Sequence[str]) -> tuple[Network, ...]:
    """Client addresses or networks (10.0.0.5, 192.168.1.0/24); ValueError names a bad one."""
    networks = []
    for entry in entries:
        try:
            networks.append(ipaddress.ip_network(entry.strip(), strict=False))
        except ValueError:
            raise ValueError(f"{entry!r} is not an IP address or network") from None
    return tuple(networks)


class Connection:
    def __init__(
        self,
        server: IppDmeServer,
        reader: asyncio.StreamReader,
        writer: asyncio.StreamWriter,
        peer: str,
    ) -> None:
        self.server = server
        self.peer = peer
        self.session = ProtocolSession(server.machine, wall_clock=server.wall_clock)
        self._reader = reader
        self._writer = writer
        self._inbox: asyncio.Queue[tuple[str, object] | None] = asyncio.Queue(INBOX_ITEMS)
        self._move: tuple[Hit, float] | None = None
        self._closing = False

    # -- from the feed (event loop) --------------------------------------------------------
    def trigger(self, hit: Hit, radius_mm: float, host_time: float, replayed: bool) -> None:
        if self.session.listening:
            self._offer(("hit", (hit, radius_mm, host_time, replayed)))

    def key(self, name: str) -> None:
        if self.session.listening:
            self._offer(("key", name))

    def position(self, hit: Hit, now: float) -> None:
        if not self.session.state.daemons:
            return
        pending = self._move is not None
        self._move = (hit, now)
        if not pending:
            self._offer(("move", None))

    def _offer(self, item: tuple[str, object]) -> None:
        try:
            self._inbox.put_nowait(item)
        except asyncio.QueueFull:
            log.warning("I++ client %s does not read its events: disconnecting it", self.peer)
            self.abort()

    def abort(self) -> None:
        self._closing = True
        self._writer.transport.abort()

    # -- the connection's life -------------------------------------------------------------
    async def run(self) -> None:
        worker = asyncio.create_task(self._work())
        try:
            await self._read()
        finally:
            self._closing = True
            with contextlib.suppress(asyncio.QueueFull):
                self._inbox.put_nowait(None)
            if not worker.done():
                try:
                    await asyncio.wait_for(worker, WRITE_TIMEOUT_S)
                except (TimeoutError, asyncio.CancelledError):
                    worker.cancel()
            self.session.end()
            self._writer.close()

    async def _read(self) -> None:
        reader = self._reader
        first = True
        while not self._closing:
            try:
                raw = await reader.readuntil(b"\n")
            except asyncio.IncompleteReadError:
                return
            except asyncio.LimitOverrunError:
                if not await self._discard_line():
                    return
                await self._inbox.put(("long", None))
                continue
            except (ConnectionError, OSError):
                return
            if first and HTTP_REQUEST.match(raw):
                log.warning(
                    "an HTTP request on the I++ port from %s (a web page?): closed", self.peer
                )
                self.abort()
                return
            first = False
            text = raw.decode("latin-1")
            line = text[:-2] if text.endswith("\r\n") else text  # a bare LF: 0007
            await self._inbox.put(("line", line))

    async def _discard_line(self) -> bool:
        while True:
            try:
                await self._reader.readuntil(b"\n")
                return True
            except asyncio.LimitOverrunError as exc:
                await self._reader.readexactly(exc.consumed)
            except (asyncio.IncompleteReadError, ConnectionError, OSError):
                return False

    async def _work(self) -> None:
        session = self.session
        while (item := await self._inbox.get()) is not None:
            kind, value = item
            if kind == "line":
                lines = await asyncio.to_thread(session.receive, value)  # type: ignore[arg-type]
            elif kind == "long":
                lines = session.overlong()
            elif kind == "hit":
                lines = session.hit(*value)  # type: ignore[misc]
            elif kind == "key":
                lines = session.key_press(value)  # type: ignore[arg-type]
            else:
                move, self._move = self._move, None
                lines = [] if move is None else session.moved(*move)
            if lines:
                self._writer.write(("\r\n".join(lines) + "\r\n").encode("ascii"))
                try:
                    await asyncio.wait_for(self._writer.drain(), WRITE_TIMEOUT_S)
                except (TimeoutError, ConnectionError, OSError):
                    self.abort()
                    return


class IppDmeServer:
    """Listens for I++ clients; `on_trigger`/`on_position` make it a point-feed listener."""

    def __init__(
        self,
        machine: Machine,
        *,
        host: str = "127.0.0.1",
        port: int = DEFAULT_PORT,
        allow: Sequence[str] = (),
        clock: Callable[[], float] = time.monotonic,
        wall_clock: Callable[[], float] = time.time,
    ) -> None:
        self.machine = machine
        self.host = host
        self.port = port
        self.allow = parse_allow(allow)
        self.clock = clock
        self.wall_clock = wall_clock
        self.connections: set[Connection] = set()
        self.refused = 0
        self._server: asyncio.Server | None = None

    async def start(self) -> None:
        self._server = await asyncio.start_server(
            self._client, self.host, self.port, limit=MAX_LINE + 2, reuse_address=True
        )
        self.port = self._server.sockets[0].getsockname()[1]
        log.info("I++ DME server listening on %s:%d", self.host, self.port)

    async def close(self) -> None:
        if self._server is not None:
            self._server.close()
        for connection in list(self.connections):
            connection.abort()
        if self._server is not None:
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(self._server.wait_closed(), WRITE_TIMEOUT_S)

    def allowed(self, address: str) -> bool:
        """Loopback always; any other client only when it is on the allow-list."""
        try:
            ip = ipaddress.ip_address(address.split("%")[0])
        except ValueError:
            return False
        if ip.is_loopback:
            return True
        mapped = getattr(ip, "ipv4_mapped", None)
        return any(ip in net or (mapped is not None and mapped in net) for net in self.allow)

    async def _client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        peername = writer.get_extra_info("peername")
        address = str(peername[0]) if peername else ""
        if not self.allowed(address) or len(self.connections) >= MAX_CLIENTS:
            self.refused += 1
            log.warning(
                "I++ client %s refused (%s)",
                address,
                "not on ippdme_allow" if not self.allowed(address) else "too many clients",
            )
            writer.close()
            return
        connection = Connection(self, reader, writer, f"{address}:{peername[1]}")
        self.connections.add(connection)
        log.info("I++ client %s connected", connection.peer)
        try:
            await connection.run()
        finally:
            self.connections.discard(connection)
            log.info("I++ client %s disconnected", connection.peer)

    # -- point-feed listener --------------------------------------------------------------
    def on_trigger(self, event: TriggerEvent) -> None:
        listening = [c for c in self.connections if c.session.listening]
        if not listening:
            return
        tool = self.machine.active_tool()
        radius = 0.0 if tool is None else tool.radius_mm
        hit = hit_of(event.point)
        for connection in listening:
            connection.trigger(hit, radius, event.point.host_time, event.replayed)

    def on_buttons(self, change: ButtonChange) -> None:
        pressed = change.buttons & change.changed
        for bit in range(pressed.bit_length()):
            if pressed & (1 << bit):
                for connection in list(self.connections):
                    connection.key(key_name(bit + 1))

    def on_position(self, point: Point) -> None:
        if not self.connections:
            return
        hit, now = hit_of(point), self.clock()
        for connection in list(self.connections):
            connection.position(hit, now)
