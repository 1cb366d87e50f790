"""Live points and probe triggers for consumers outside the HTTP API (the I++ DME server, the
generic point outputs), on the event loop.

This is the one place those consumers touch the pipeline's subscriber interface, the same
one the WebSocket stream uses: a bounded subscription whose notify callback, on the reader
thread, only schedules one drain on the loop. A consumer sees each trigger once, in order,
after the trigger sink has stored it, with exactly the point the stream sends; of the live
points it sees the newest of every batch (positions, not a recording); button changes in order.
"""

from __future__ import annotations

import asyncio
import logging
from typing import TYPE_CHECKING, Protocol

from aacmm_daemon.driver import ButtonChange, PointBatch, TriggerEvent

if TYPE_CHECKING:
    from aacmm_daemon.driver import Point, PointPipeline

log = logging.getLogger(__name__)

FEED_MAX_POINTS = 256


class PointListener(Protocol):
    def on_trigger(self, event: TriggerEvent) -> None: ...

    def on_position(self, point: Point) -> None: ...

    def on_buttons(self, change: ButtonChange) -> None: ...


class PointFeed:
    """Fans the pipeline out to listeners on the loop; start() on the loop, close() there."""

    def __init__(self, pipeline: PointPipeline) -> None:
        self._pipeline = pipeline
        self._listeners: list[PointListener] = []
        self._loop: asyncio.AbstractEventLoop | None = None
        self._subscription = None
        self._woken = False
        self.listener_errors = 0

    def add(self, listener: PointListener) -> None:
        self._listeners.append(listener)

    def remove(self, listener: PointListener) -> None:
        if listener in self._listeners:
            self._listeners.remove(listener)

    def start(self) -> None:
        self._loop = asyncio.get_running_loop()
        self._subscription = self._pipeline.subscribe(notify=self._wake, max_points=FEED_MAX_POINTS)

    def close(self) -> None:
        if self._subscription is not None:
            self._subscription.close()
            self._subscription = None

    def _wake(self) -> None:
        """Reader thread: one scheduled drain however many batches arrive meanwhile."""
        if self._woken or self._loop is None:
            return
        self._woken = True
        try:
            self._loop.call_soon_threadsafe(self._drain)
        except RuntimeError:
            self._woken = False  # the loop is closed: the daemon is stopping

    def _drain(self) -> None:
        self._woken = False
        subscription = self._subscription
        if subscription is None:
            return
        latest: PointBatch | None = None
        for item in subscription.drain():
            if isinstance(item, PointBatch):
                latest = item
            elif isinstance(item, TriggerEvent):
                if latest is not None:
                    self._position(latest)
                    latest = None
                self._each("on_trigger", item)
            elif isinstance(item, ButtonChange):
                self._each("on_buttons", item)
        if latest is not None:
            self._position(latest)

    def _position(self, batch: PointBatch) -> None:
        if len(batch):
            self._each("on_position", batch.point(len(batch) - 1))

    def _each(self, method: str, value: object) -> None:
        for listener in list(self._listeners):
            try:
                getattr(listener, method)(value)
            except Exception:
                self.listener_errors += 1
                log.exception("a point listener failed on %s", method)
