"""Helpers of the link tests: a real emulator on a real pty, a real ArmLink through pyserial."""

from __future__ import annotations

import contextlib
import select
import socket
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from waiting import wait_for as poll

from aacmm_daemon.driver import (
    ArmLink,
    ButtonChange,
    CompensationModel,
    PointBatch,
    PointPipeline,
    Reconnect,
    TriggerEvent,
)
from aacmm_daemon.emulator import DeviceEngine, EmulatedArm, Faults, PtyEmulator
from aacmm_daemon.kinematics import paper_truth
from firmware_protocol import StreamDecoder

MIN_WAIT_S = 30.0
"""No wait for something that must happen gives up sooner: a loaded machine is only slower."""


def wait_for(condition: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``condition`` until it holds; ``timeout`` (at least `MIN_WAIT_S`) is a failure."""
    poll(condition, max(timeout, MIN_WAIT_S), what)


class Rig:
    """Emulator + pipeline + link; a background drain keeps every item a subscriber sees."""

    def __init__(
        self,
        arm: EmulatedArm,
        *,
        faults: Faults | None = None,
        link_path: Path | None = None,
        sink: Callable[[TriggerEvent], Any] | None = None,
        **link_options: Any,
    ) -> None:
        self.arm = arm
        self.port = PtyEmulator(arm, link=link_path, faults=faults or Faults()).start()
        self.stored: list[TriggerEvent] = []
        self.pipeline = PointPipeline(trigger_sink=self.stored.append if sink is None else sink)
        self.items: list[PointBatch | TriggerEvent | ButtonChange] = []
        self._wake = threading.Event()
        self.sub = self.pipeline.subscribe(notify=self._wake.set, max_points=1_000_000)
        self._options = {
            "reconnect": Reconnect(initial_s=0.05, max_s=0.2),
            "model": CompensationModel(paper_truth(), 1),
            **link_options,
        }
        target = str(link_path) if link_path is not None else self.port.path
        self.link = ArmLink(target, self.pipeline, **self._options)
        self._stopping = threading.Event()
        self._drainer = threading.Thread(target=self._drain, daemon=True)

    def retarget(self, target: str) -> None:
        """Open ``target`` (a path or URL of our own making) instead of the pty (before start)."""
        self.link = ArmLink(target, self.pipeline, **self._options)

    def start(self, wait: bool = True) -> Rig:
        self._drainer.start()
        self.link.start()
        if wait:
            assert self.link.wait_connected(MIN_WAIT_S), (
                f"link never streamed: {self.link.last_error}"
            )
        return self

    def _drain(self) -> None:
        while not self._stopping.is_set():
            self._wake.wait(0.05)
            self._wake.clear()
            self.items.extend(self.sub.drain())

    def batches(self) -> list[PointBatch]:
        return [item for item in list(self.items) if isinstance(item, PointBatch)]

    def triggers(self) -> list[TriggerEvent]:
        return [item for item in list(self.items) if isinstance(item, TriggerEvent)]

    def points_since(self, count: int) -> int:
        return sum(len(b) for b in self.batches()) - count

    def column(self, name: str) -> np.ndarray:
        return self.columns(name)[0]

    def columns(self, *names: str) -> tuple[np.ndarray, ...]:
        """Columns of one snapshot of the batches, so that they line up row for row while
        the drain thread goes on appending."""
        batches = self.batches()
        if not batches:
            return tuple(np.empty(0) for _ in names)
        return tuple(np.concatenate([getattr(b, name) for b in batches]) for name in names)

    def stop(self) -> None:
        self.link.stop()
        self._stopping.set()
        self._drainer.join(2.0)
        self.items.extend(self.sub.drain())
        self.port.stop()


class EngineServer:
    """The emulated arm's protocol engine on a TCP port, for ``socket://`` URLs.

    ``uart=True`` makes it a UART arm: it cannot see a host go, so it keeps doing what the
    last host asked (SPEC section 14, "Host change"). ``commands`` lists the TYPE of every
    frame a host sent, per connection; while ``deaf`` the arm hears nothing but still sends.
    """

    def __init__(self, arm: EmulatedArm, uart: bool = False) -> None:
        self.engine = DeviceEngine(arm)
        self.uart = uart
        self.deaf = False
        self.commands: list[list[int]] = []
        self._listener = socket.create_server(("127.0.0.1", 0))
        self.port = self._listener.getsockname()[1]
        self.url = f"socket://127.0.0.1:{self.port}"
        self._stopping = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)

    def __enter__(self) -> EngineServer:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stopping.set()
        self._thread.join(2.0)
        self._listener.close()

    def _serve(self) -> None:
        self._listener.settimeout(0.1)
        while not self._stopping.is_set():
            try:
                conn, _ = self._listener.accept()
            except TimeoutError:
                continue
            self.commands.append([])
            with conn, contextlib.suppress(ConnectionError):
                self._talk(conn, StreamDecoder())
            if not self.uart:  # the host hanging up is an unplug, as far as the arm can tell
                self.engine.reset_link()

    def _talk(self, conn: socket.socket, heard: StreamDecoder) -> None:
        while not self._stopping.is_set():
            ready, _, _ = select.select([conn], [], [], 0.002)
            out = []
            if ready:
                data = conn.recv(4096)
                if not data:
                    return
                if not self.deaf:
                    self.commands[-1] += [int(f.message.TYPE) for f in heard.feed(data)]
                    out += self.engine.receive(data)
            out += self.engine.poll()
            if out:
                conn.sendall(b"".join(out))
