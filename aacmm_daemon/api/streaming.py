"""Live points to WebSocket and SSE clients: one pipeline subscription per client.

Each client has its own bounded subscription, so a client that reads slowly loses its own
oldest live points (counted) and never holds up the reader thread or another client. Points are
decimated per client to the rate it asked for, on the device clock; probe triggers and button
changes always go through, at once. The reader thread only sets a flag and wakes the loop, and
only when the client has something to send: a point due at its rate, or an event.

When several points are due at once (a full-rate client, or one catching up on a backlog), a
WebSocket client gets them in one "points" message: one send and one frame for a whole read
instead of one per point, which is most of the cost of a 1 kHz stream. A single due point keeps
its own "point" message, so a client at the default rate sees what it always saw. Events are
never batched and keep their place between the points.
"""

from __future__ import annotations

import asyncio
import json
import logging
import threading
from collections.abc import AsyncIterator
from dataclasses import dataclass
from types import TracebackType
from typing import TYPE_CHECKING, Any

from aacmm_daemon.driver import ButtonChange, PointBatch, TriggerEvent

if TYPE_CHECKING:
    from aacmm_daemon.driver import PointPipeline

log = logging.getLogger(__name__)

DEFAULT_RATE_HZ = 30.0
MAX_RATE_HZ = 10_000.0
CLIENT_MAX_POINTS = 4096
MAX_BATCH_POINTS = 256
"""Points in one "points" message at most, so a backlog goes out as frames of bounded size."""


@dataclass(frozen=True)
class Message:
    type: str
    text: str


def _dumps(payload: dict[str, Any]) -> str:
    return json.dumps(payload, separators=(",", ":"), allow_nan=False)


class Decimator:
    """Keeps points spaced by 1/rate on the device clock; rate 0 keeps every point."""

    def __init__(self, rate_hz: float) -> None:
        self.period_us = 0.0 if rate_hz <= 0 else 1e6 / rate_hz
        self._next: float | None = None
        self._last: int | None = None

    def due(self, device_time_us: int) -> bool:
        """Whether a point at this device time would be kept (read from the reader thread:
        a slightly stale answer only makes one wake-up early or one batch late)."""
        following, last = self._next, self._last
        if not self.period_us or following is None or last is None:
            return True
        return device_time_us >= following or device_time_us < last

    def select(self, device_time_us: list[int]) -> list[int]:
        if not self.period_us:
            return list(range(len(device_time_us)))
        keep: list[int] = []
        period = self.period_us
        for i, t in enumerate(device_time_us):
            if self._last is not None and t < self._last:
                self._next = None  # the device clock restarted: a new boot
            self._last = t
            if self._next is None or t >= self._next:
                keep.append(i)
                late = self._next is None or t - self._next >= period
                self._next = t + period if late else self._next + period
        return keep


class ClientStream:
    """One client's view of the pipeline; use as `async with`, then iterate `messages()`."""

    def __init__(self, hub: StreamHub, rate_hz: float) -> None:
        self._hub = hub
        self._decimator = Decimator(rate_hz)
        self._event = asyncio.Event()
        self._loop = asyncio.get_running_loop()
        self._woken = False
        self._closed = False
        self._subscription = hub.pipeline.subscribe(
            notify=self._wake, max_points=hub.max_points, wake_if=self._has_work
        )

    def _has_work(self, item: PointBatch | TriggerEvent | ButtonChange) -> bool:
        """Reader thread: a batch of points none of which is due yet does not wake the loop
        (a 30 Hz client is woken about 30 times a second, not at every read)."""
        if not isinstance(item, PointBatch) or not len(item):
            return True
        return self._decimator.due(int(item.device_time_us[-1]))

    def _wake(self) -> None:
        """Reader thread: schedule one wake-up per drain, however many batches arrive."""
        if self._woken:
            return
        self._woken = True
        try:
            self._loop.call_soon_threadsafe(self._event.set)
        except RuntimeError:
            self._woken = False  # the loop is closed: the daemon is stopping

    def close(self) -> None:
        """End `messages()` (from the loop thread)."""
        self._closed = True
        self._event.set()

    @property
    def dropped_points(self) -> int:
        return self._subscription.dropped_points

    async def __aenter__(self) -> ClientStream:
        self._hub._register(self)
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        self._subscription.close()
        self._hub._unregister(self)

    async def messages(
        self, keepalive_s: float | None = None, batch: bool = False
    ) -> AsyncIterator[Message | None]:
        """Messages in arrival order; None after `keepalive_s` of silence. With `batch`,
        consecutive due points go out as one "points" message (see the module's docstring)."""
        while not self._closed:
            if keepalive_s is None:
                await self._event.wait()
            else:
                try:
                    await asyncio.wait_for(self._event.wait(), keepalive_s)
                except TimeoutError:
                    yield None
                    continue
            self._event.clear()
            self._woken = False
            for message in self._format(self._subscription.drain(), batch):
                yield message

    def _format(
        self, items: list[PointBatch | TriggerEvent | ButtonChange], batch: bool
    ) -> list[Message]:
        """The drained items as messages: runs of points joined when `batch`, events alone."""
        out: list[Message] = []
        run: list[str] = []
        for item in items:
            if isinstance(item, PointBatch):
                run.extend(self._points(item))
                continue
            out.extend(_point_messages(run, batch))
            run = []
            if isinstance(item, TriggerEvent):
                out.extend(self._message("trigger", self._hub.trigger_payload(item)))
            else:
                out.extend(self._message("button", {"type": "button", **item.to_dict()}))
        out.extend(_point_messages(run, batch))
        return out

    def _points(self, batch: PointBatch) -> list[str]:
        """The batch's due points, each encoded as a "point" message."""
        if not self._decimator.period_us:
            rows = batch.to_dicts()
        else:
            keep = self._decimator.select(batch.device_time_us.tolist())
            rows = [batch.point(i).to_dict() for i in keep]
        return [m.text for row in rows for m in self._message("point", {"type": "point", **row})]

    def _message(self, kind: str, payload: dict[str, Any]) -> list[Message]:
        """The message, or none when it holds a non-finite number (a parameter set that
        overflows): JSON cannot carry it, and the stream must go on for the next one."""
        try:
            return [Message(kind, _dumps(payload))]
        except ValueError:
            self._hub.count_unencodable(kind, payload)
            return []


def _point_messages(texts: list[str], batch: bool) -> list[Message]:
    """Encoded point messages as sent: one each, or joined into "points" messages of at most
    MAX_BATCH_POINTS (a lone point stays a "point" message)."""
    if not batch:
        return [Message("point", text) for text in texts]
    out: list[Message] = []
    for start in range(0, len(texts), MAX_BATCH_POINTS):
        chunk = texts[start : start + MAX_BATCH_POINTS]
        if len(chunk) == 1:
            out.append(Message("point", chunk[0]))
        else:
            out.append(Message("points", '{"type":"points","points":[' + ",".join(chunk) + "]}"))
    return out


class StreamHub:
    """All live client streams, so that metrics can count them and shutdown can end them."""

    def __init__(self, pipeline: PointPipeline, max_points: int = CLIENT_MAX_POINTS) -> None:
        self.pipeline = pipeline
        self.max_points = max_points
        self._lock = threading.Lock()
        self._clients: set[ClientStream] = set()
        self._dropped_closed = 0
        self._unencodable = 0
        self._closing = False

    def client(self, rate_hz: float) -> ClientStream:
        """A new client stream (call on the event loop)."""
        return ClientStream(self, rate_hz)

    @staticmethod
    def trigger_payload(event: TriggerEvent) -> dict[str, Any]:
        stored = event.stored
        return {
            "type": "trigger",
            **event.point.to_dict(),
            "event_id": event.event_id,
            "boot_id": event.boot_id,
            "serial": event.serial,
            "replayed": event.replayed,
            "session_id": None if stored is None else stored.session_id,
            "point_id": None if stored is None else stored.point_id,
        }

    def count_unencodable(self, kind: str, payload: dict[str, Any]) -> None:
        with self._lock:
            self._unencodable += 1
            first = self._unencodable == 1
        if first or kind == "trigger":
            log.warning(
                "a %s message was not streamed: it holds a non-finite number (parameter set %s)",
                kind,
                payload.get("parameter_set_id"),
            )

    def close_all(self) -> None:
        """End every stream now and refuse new ones (graceful shutdown; loop thread)."""
        with self._lock:
            self._closing = True
            clients = list(self._clients)
        for client in clients:
            client.close()

    def _register(self, client: ClientStream) -> None:
        with self._lock:
            self._clients.add(client)
            closing = self._closing
        if closing:
            client.close()

    def _unregister(self, client: ClientStream) -> None:
        with self._lock:
            self._clients.discard(client)
            self._dropped_closed += client.dropped_points

    def stats(self) -> dict[str, int]:
        with self._lock:
            clients = list(self._clients)
            dropped = self._dropped_closed
            unencodable = self._unencodable
        return {
            "clients": len(clients),
            "dropped_points": dropped + sum(c.dropped_points for c in clients),
            "unencodable_messages": unencodable,
        }
