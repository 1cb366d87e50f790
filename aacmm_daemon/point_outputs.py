"""Generic point output: one ASCII line `X,Y,Z` (or `X,Y,Z,I,J,K`) with CR LF per probe
trigger, what inspection software's "generic / manual CMM" input reads.

Targets:
- ``tcp://HOST:PORT`` — the daemon connects to the program's TCP input (the usual case: the
  program listens), and reconnects with back-off whenever the connection drops;
- ``tcp-listen://HOST:PORT`` — the daemon listens (loopback only) and sends every line to every
  connected client;
- a serial device (``/dev/ttyUSB0``, ``COM3``, any pyserial URL), optionally ``?baud=9600``
  (the default) — for programs that read a COM port (through a null-modem or virtual pair).

``?ijk=1`` appends the probe direction. X, Y, Z in mm with 4 decimals, I, J, K with 6, in the
arm's base frame. A trigger is sent only to a target that is connected at that moment: lines
are never queued for a later connection, so nothing stale arrives, and the arm never waits.
"""

from __future__ import annotations

import asyncio
import contextlib
import ipaddress
import logging
import queue
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING
from urllib.parse import parse_qs, urlsplit

if TYPE_CHECKING:
    from aacmm_daemon.driver import ButtonChange, Point, TriggerEvent

log = logging.getLogger(__name__)

RETRY_MIN_S = 0.5
RETRY_MAX_S = 5.0
CONNECT_TIMEOUT_S = 5.0
PENDING_LINES = 256


class OutputError(ValueError):
    """A --point-output target that cannot be used; the message says how to write one."""


@dataclass(frozen=True)
class Target:
    kind: str  # "connect", "listen" or "serial"
    address: str  # host for TCP, the device for serial
    port: int = 0
    ijk: bool = False
    baudrate: int = 9600

    def __str__(self) -> str:
        return self.address if self.kind == "serial" else f"{self.kind} {self.address}:{self.port}"


def parse_target(text: str) -> Target:
    base, _, query_text = text.partition("?")
    query = parse_qs(query_text, keep_blank_values=True)
    unknown = sorted(set(query) - {"ijk", "baud"})
    if unknown:
        raise OutputError(f"{text}: unknown option(s) {', '.join(unknown)} (ijk=1, baud=N)")
    ijk = query.get("ijk", ["0"])[-1] in ("1", "true", "yes")
    if base.startswith(("tcp://", "tcp-listen://")):
        parts = urlsplit(base)
        try:
            port = parts.port
        except ValueError:
            port = None
        if not parts.hostname or port is None or parts.path not in ("", "/"):
            raise OutputError(f"{text}: write tcp://HOST:PORT or tcp-listen://HOST:PORT")
        kind = "connect" if parts.scheme == "tcp" else "listen"
        if kind == "listen" and not _loopback(parts.hostname):
            raise OutputError(
                f"{text}: tcp-listen serves loopback only (measurements carry no "
                "authentication); let the program listen and use tcp://HOST:PORT instead"
            )
        return Target(kind, parts.hostname, port, ijk)
    if "://" in base and not base.startswith(("socket://", "rfc2217://", "loop://")):
        raise OutputError(f"{text}: use tcp://, tcp-listen:// or a serial device")
    try:
        baud = int(query.get("baud", ["9600"])[-1])
    except ValueError:
        raise OutputError(f"{text}: baud must be a number of bits per second") from None
    if not base:
        raise OutputError("an empty --point-output target")
    return Target("serial", base, ijk=ijk, baudrate=baud)


def _loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def format_line(point: Point, ijk: bool) -> bytes:
    text = f"{point.x_mm:.4f},{point.y_mm:.4f},{point.z_mm:.4f}"
    if ijk:
        i, j, k = point.ijk
        text += f",{i:.6f},{j:.6f},{k:.6f}"
    return (text + "\r\n").encode("ascii")


class PointOutput:
    """One target, a point-feed listener; start() and close() on the event loop."""

    def __init__(self, target: Target) -> None:
        self.target = target
        self.sent = 0
        self.dropped = 0
        self._writers: set[asyncio.StreamWriter] = set()
        self._task: asyncio.Task[None] | None = None
        self._server: asyncio.Server | None = None
        self._serial: _SerialWriter | None = None

    async def start(self) -> None:
        kind = self.target.kind
        if kind == "connect":
            self._task = asyncio.create_task(self._connect_forever())
        elif kind == "listen":
            self._server = await asyncio.start_server(
                self._listener_client, self.target.address, self.target.port
            )
            self.port = self._server.sockets[0].getsockname()[1]
        else:
            self._serial = _SerialWriter(self.target)
            self._serial.start()
        log.info("point output: %s", self.target)

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        if self._server is not None:
            self._server.close()
        for writer in list(self._writers):
            writer.transport.abort()
        if self._serial is not None:
            await asyncio.to_thread(self._serial.stop)

    @property
    def connected(self) -> bool:
        """Whether a trigger now would be sent somewhere."""
        if self._serial is not None:
            return self._serial.is_open
        return bool(self._writers)

    def on_position(self, point: Point) -> None:
        """Only triggers are sent."""

    def on_buttons(self, change: ButtonChange) -> None:
        """Only triggers are sent."""

    def on_trigger(self, event: TriggerEvent) -> None:
        line = format_line(event.point, self.target.ijk)
        if self._serial is not None:
            if self._serial.offer(line):
                self.sent += 1
            else:
                self.dropped += 1
            return
        if not self._writers:
            self.dropped += 1
            return
        for writer in list(self._writers):
            if writer.transport.get_write_buffer_size() > 64 * 1024:
                writer.transport.abort()  # the other side stopped reading
                self._writers.discard(writer)
                continue
            writer.write(line)
        self.sent += 1

    async def _connect_forever(self) -> None:
        delay = RETRY_MIN_S
        target = self.target
        while True:
            try:
                reader, writer = await asyncio.wait_for(
                    asyncio.open_connection(target.address, target.port), CONNECT_TIMEOUT_S
                )
            except (OSError, TimeoutError) as exc:
                log.debug("point output %s: %s; retrying in %.1f s", target, exc, delay)
                await asyncio.sleep(delay)
                delay = min(2 * delay, RETRY_MAX_S)
                continue
            log.info("point output %s connected", target)
            delay = RETRY_MIN_S
            self._writers.add(writer)
            try:
                while await reader.read(4096):
                    pass  # whatever the program sends back is not for us
            except (ConnectionError, OSError):
                pass
            finally:
                self._writers.discard(writer)
                writer.transport.abort()
            log.info("point output %s disconnected; reconnecting", target)

    async def _listener_client(
        self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter
    ) -> None:
        self._writers.add(writer)
        try:
            while await reader.read(4096):
                pass
        except (ConnectionError, OSError):
            pass
        finally:
            self._writers.discard(writer)
            writer.transport.abort()


class _SerialWriter:
    """A serial port written from its own thread, reopened with back-off when it fails."""

    def __init__(self, target: Target) -> None:
        self.target = target
        self._lines: queue.Queue[bytes | None] = queue.Queue(PENDING_LINES)
        self._open = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="point-output", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        with contextlib.suppress(queue.Full):
            self._lines.put_nowait(None)
        self._thread.join(5.0)

    @property
    def is_open(self) -> bool:
        return self._open.is_set()

    def offer(self, line: bytes) -> bool:
        if not self._open.is_set():
            return False
        try:
            self._lines.put_nowait(line)
        except queue.Full:
            return False
        return True

    def _run(self) -> None:
        import serial

        delay = RETRY_MIN_S
        while not self._stop.is_set():
            try:
                port = serial.serial_for_url(
                    self.target.address, baudrate=self.target.baudrate, write_timeout=2.0
                )
            except (serial.SerialException, OSError, ValueError) as exc:
                log.debug("point output %s: %s", self.target, exc)
                self._stop.wait(delay)
                delay = min(2 * delay, RETRY_MAX_S)
                continue
            delay = RETRY_MIN_S
            self._open.set()
            try:
                while (line := self._lines.get()) is not None:
                    port.write(line)
            except (serial.SerialException, OSError) as exc:
                log.warning("point output %s failed: %s; reopening", self.target, exc)
            finally:
                self._open.clear()
                port.close()
