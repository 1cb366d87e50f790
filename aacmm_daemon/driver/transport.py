"""The serial port: opened fresh at every connect, read and written from the reader thread.

A filesystem path is resolved at every open, so a udev symlink such as ``/dev/aacmm`` that
disappears on unplug and reappears on replug is followed to whatever it points at now.
Anything with ``://`` is a pyserial URL (``socket://``, ``loop://``, ``rfc2217://``).

A USB-serial adapter (FTDI) holds received bytes for up to 16 ms before passing them on; a
real serial device is therefore asked for low-latency mode at every open, which the kernel
grants or refuses (a pty, a CDC-ACM device and other platforms have no such setting).
"""

from __future__ import annotations

import logging
import os
import select
import stat
import threading
import time

import serial

from aacmm_daemon.driver.errors import TransportError

log = logging.getLogger(__name__)

DEFAULT_BAUDRATE = 921_600
"""Ignored by USB CDC-ACM and ptys; matters only for a real UART."""

READ_BYTES = 65536
"""At most this much per read: the bulk decoder's cost per frame is flat beyond it."""


PTY_MAJORS = frozenset({3, *range(136, 144)})
"""Linux device majors of pty slaves: legacy BSD ptys and the Unix98 /dev/pts range."""


def is_url(target: str) -> bool:
    return "://" in target


def is_pty(path: str) -> bool:
    """Whether ``path`` is the slave side of a pseudo-terminal (an emulated arm, a tunnel)."""
    try:
        mode = os.stat(path)
    except OSError:
        return False
    return stat.S_ISCHR(mode.st_mode) and os.major(mode.st_rdev) in PTY_MAJORS


def request_low_latency(port: serial.SerialBase, name: str) -> bool:
    """Ask the driver to pass on every byte at once; whether it agreed. Never raises."""
    try:
        port.set_low_latency_mode(True)
    except (AttributeError, NotImplementedError, ValueError, OSError) as exc:
        log.debug("%s has no low-latency mode; reads may lag by the adapter's timer: %s", name, exc)
        return False
    log.debug("%s is in low-latency mode", name)
    return True


def _descriptor(port: serial.SerialBase) -> int | None:
    """The port's file descriptor, if its kind has one to wait on (not ``loop://``) and reads
    it plainly (a ``spy://`` port logs in a read of its own, which is kept)."""
    kind = type(port)
    owner = next((c for c in kind.__mro__ if "fileno" in vars(c)), None)
    if owner is None or kind.read is not getattr(owner, "read", None):
        return None
    try:
        fd = port.fileno()
    except (AttributeError, NotImplementedError, serial.SerialException, OSError):
        return None
    return fd if isinstance(fd, int) and fd >= 0 else None


class Transport:
    """One pyserial port; ``receive`` waits at most ``read_timeout_s`` and returns what is there."""

    def __init__(
        self,
        target: str,
        baudrate: int = DEFAULT_BAUDRATE,
        read_timeout_s: float = 0.02,
        write_timeout_s: float = 1.0,
    ) -> None:
        if not target:
            raise ValueError("no serial device given: pass a device path or a pyserial URL")
        self.target = target
        self.baudrate = baudrate
        self.read_timeout_s = read_timeout_s
        self.write_timeout_s = write_timeout_s
        self.resolved: str | None = None
        self.low_latency: bool | None = None
        """At the last open: whether low-latency mode was granted; None if not asked for."""
        self._port: serial.SerialBase | None = None
        self._fd: int | None = None
        self._write_lock = threading.Lock()

    @property
    def name(self) -> str:
        """The target as given, with what it resolved to when that differs (a symlink)."""
        if self.resolved is None or self.resolved == self.target:
            return self.target
        return f"{self.target} ({self.resolved})"

    @property
    def is_open(self) -> bool:
        return self._port is not None

    def open(self) -> None:
        """Open the port; a path is resolved now (the symlink may point elsewhere than before)."""
        self.close()
        if is_url(self.target):
            resolved, extra = self.target, {}
        else:
            resolved = os.path.realpath(self.target)
            if not os.path.exists(resolved):
                raise TransportError(
                    f"{self.target} does not exist: is the arm plugged in and powered?"
                )
            extra = {"exclusive": True}
        try:
            port = serial.serial_for_url(
                resolved,
                baudrate=self.baudrate,
                timeout=self.read_timeout_s,
                write_timeout=self.write_timeout_s,
                **extra,
            )
        except (serial.SerialException, OSError, ValueError) as exc:
            raise TransportError(f"cannot open {self.target} ({resolved}): {exc}") from exc
        self.resolved = resolved
        self._port = port
        self._fd = _descriptor(port)
        real_device = not is_url(self.target) and not is_pty(resolved)
        self.low_latency = request_low_latency(port, self.name) if real_device else None

    def transfer_s(self, nbytes: int) -> float:
        """How long ``nbytes`` take on the line: 10 bits a byte (8N1) on a real UART, none on
        a pty or URL (no line rate)."""
        if self.low_latency is None:
            return 0.0
        return nbytes * 10.0 / self.baudrate

    def _require(self) -> serial.SerialBase:
        if self._port is None:
            raise TransportError(f"{self.name} is not open")
        return self._port

    def receive(self, timeout_s: float) -> bytes:
        """Everything there once a first byte is, waiting at most ``timeout_s`` for it (and
        never longer than the read timeout, so that stop() is noticed); b"" if none came.

        A port with a file descriptor (a tty, a pty, ``socket://``) is waited on with select
        and read with one os.read: at 1 kHz a read comes per frame, and pyserial's read costs
        several system calls more each time. Other URL schemes go through pyserial.
        """
        port = self._require()
        timeout_s = min(max(timeout_s, 0.0), self.read_timeout_s)
        if self._fd is None:
            return self._read_port(port, timeout_s)
        try:
            ready, _, _ = select.select((self._fd,), (), (), timeout_s)
            if not ready:
                return b""
            data = os.read(self._fd, READ_BYTES)
        except BlockingIOError:
            return b""
        except (OSError, ValueError) as exc:
            raise TransportError(f"reading {self.name} failed: {exc}") from exc
        if not data:
            raise TransportError(f"{self.name} was closed by the other end (unplugged?)")
        return data

    def _read_port(self, port: serial.SerialBase, timeout_s: float) -> bytes:
        """pyserial's read, for ports without a descriptor: it waits the port's read timeout
        or not at all, so a shorter wait is slept out first."""
        try:
            waiting = port.in_waiting
            if not waiting and timeout_s < self.read_timeout_s:
                time.sleep(timeout_s)
                waiting = port.in_waiting
                if not waiting:
                    return b""
            data = port.read(max(1, waiting))
            if data and not waiting:
                more = port.in_waiting
                if more:
                    data += port.read(more)
        except (serial.SerialException, OSError) as exc:
            raise TransportError(f"reading {self.name} failed: {exc}") from exc
        return data

    def write(self, data: bytes) -> None:
        """Whole frames only; serialised so that commands from two threads never interleave."""
        with self._write_lock:
            port = self._require()
            try:
                port.write(data)
            except (serial.SerialException, OSError) as exc:
                raise TransportError(f"writing to {self.name} failed: {exc}") from exc

    def cancel_read(self) -> None:
        """Wake a blocked pyserial read (stop()); a no-op for URL schemes that cannot. A wait
        on the descriptor ends by itself within the read timeout."""
        port = self._port
        cancel = getattr(port, "cancel_read", None)
        if cancel is not None:
            try:
                cancel()
            except (serial.SerialException, OSError, AttributeError) as exc:
                log.debug("waking the reader of %s failed: %s", self.target, exc)

    def close(self) -> None:
        port, self._port, self._fd = self._port, None, None
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError) as exc:
                log.warning("closing %s failed: %s", self.name, exc)
