"""A plain I++ DME client over a real TCP socket, for the tests: it sends command lines and
reads response lines, keeping the events (E0000, daemon tags) that arrive meanwhile."""

from __future__ import annotations

import re
import socket
import time

TIMEOUT_S = 20.0
_ERROR = re.compile(r'! Error\((\d), (\d{4}), "[^"]*", "([^"]*)"\)')


class IppClient:
    def __init__(self, port: int) -> None:
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=TIMEOUT_S)
        self.buffer = b""
        self.events: list[str] = []
        self.tag = 0

    def close(self) -> None:
        self.sock.close()

    def __enter__(self) -> IppClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def send_raw(self, data: bytes) -> None:
        self.sock.sendall(data)

    def line(self) -> str:
        deadline = time.monotonic() + TIMEOUT_S
        while b"\r\n" not in self.buffer:
            if time.monotonic() > deadline:
                raise TimeoutError(f"no response line; have {self.buffer!r}")
            data = self.sock.recv(65536)
            if not data:
                raise ConnectionError("the server closed the connection")
            self.buffer += data
        line, self.buffer = self.buffer.split(b"\r\n", 1)
        text = line.decode("ascii")
        assert all(32 <= ord(c) <= 126 for c in text), text
        return text

    def transaction(self, method: str, *, event: bool = False) -> list[str]:
        """Send with the next tag; the lines of that transaction up to its %."""
        self.tag += 1
        tag = f"E{self.tag:04d}" if event else f"{self.tag:05d}"
        self.send_raw(f"{tag} {method}\r\n".encode("ascii"))
        return self.until(tag)

    def until(self, tag: str) -> list[str]:
        lines = []
        while True:
            line = self.line()
            if not line.startswith(tag + " "):
                self.events.append(line)
                continue
            lines.append(line)
            if line == f"{tag} %":
                return lines

    def ok(self, method: str, *, event: bool = False) -> list[str]:
        lines = self.transaction(method, event=event)
        tag = lines[0][:5]
        assert lines[0] == f"{tag} &", lines
        assert not any(" ! " in line for line in lines), lines
        return [line[8:] for line in lines[1:-1]]

    def wait_event(self, prefix: str) -> str:
        """The next event starting with `prefix` (e.g. 'E0000 # PtMeas')."""
        while True:
            for i, line in enumerate(self.events):
                if line.startswith(prefix):
                    return self.events.pop(i)
            self.events.append(self.line())


def error_codes(lines: list[str]) -> list[int]:
    return [int(m.group(2)) for line in lines if (m := _ERROR.search(line))]


def values(data: str) -> list[float]:
    """The numbers of `PtMeas(X(1), ...)` or `X(1), Y(2)`, in order."""
    return [float(v) for v in re.findall(r"[-+]?\d+\.\d+(?:[eE][-+]?\d+)?", data)]
