"""Where compensated points go: the latest point, subscribers' bounded queues, the trigger sink.

The reader thread publishes; the API's event loop drains. Publishing never blocks on a
subscriber: a subscriber that falls behind loses its oldest live points (counted), never an
event. A probe trigger reaches persistence before anyone is told about it, and where it was
stored (what the sink returns) travels with it; if persistence fails the trigger waits, in
order, and is offered again later.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable

from aacmm_daemon.driver.points import ButtonChange, Point, PointBatch, StoredAt, TriggerEvent

log = logging.getLogger(__name__)

Item = PointBatch | TriggerEvent | ButtonChange
TriggerSink = Callable[[TriggerEvent], StoredAt | None]

SINK_RETRY_S = 0.1
SINK_RETRY_MAX_S = 5.0


class Subscription:
    """One consumer's queue: bounded in live points, unbounded (and rare) in events."""

    def __init__(
        self,
        pipeline: PointPipeline,
        notify: Callable[[], object] | None,
        max_points: int,
        wake_if: Callable[[Item], bool] | None = None,
    ) -> None:
        if max_points < 1:
            raise ValueError(f"a subscription must hold at least one point, got {max_points}")
        self.max_points = max_points
        self.dropped_points = 0
        self._pipeline = pipeline
        self._notify = notify
        self._wake_if = wake_if
        self._lock = threading.Lock()
        self._items: deque[Item] = deque()
        self._points = 0
        self.closed = False

    def _push(self, item: Item) -> int:
        """Queue one item; returns the live points dropped to make room."""
        dropped = 0
        with self._lock:
            self._items.append(item)
            if isinstance(item, PointBatch):
                self._points += len(item)
                if self._points > self.max_points:
                    dropped = self._trim(self._points - self.max_points)
                    self.dropped_points += dropped
        if self._notify is not None and (self._wake_if is None or self._wake_if(item)):
            try:
                self._notify()
            except Exception:
                self._pipeline.notify_errors += 1
                log.exception("a point subscriber's notify callback failed")
        return dropped

    def _trim(self, excess: int) -> int:
        items, dropped, i = self._items, 0, 0
        while excess > 0:
            item = items[i]
            if not isinstance(item, PointBatch):
                i += 1
                continue
            n = len(item)
            if n <= excess:
                del items[i]
                excess -= n
                dropped += n
            else:
                items[i] = item[excess:]
                dropped += excess
                excess = 0
        self._points -= dropped
        return dropped

    @property
    def queued_points(self) -> int:
        return self._points

    def drain(self) -> list[Item]:
        """Everything queued, in arrival order; the queue is empty afterwards."""
        with self._lock:
            items = list(self._items)
            self._items.clear()
            self._points = 0
        return items

    def close(self) -> None:
        self.closed = True
        self._pipeline._unsubscribe(self)


class PointPipeline:
    """Fan-out of live points and events (it computes nothing: points come compensated)."""

    def __init__(
        self,
        trigger_sink: TriggerSink | None = None,
        *,
        clock: Callable[[], float] = time.monotonic,
        background: bool = False,
    ) -> None:
        """``background``: the sink runs on a thread of its own, so the reader thread never
        waits for a commit (the daemon's choice); otherwise on the publishing thread."""
        self._sink = trigger_sink
        self._clock = clock
        self._flushing = threading.Lock()
        self._work = threading.Event()
        self._closed = False
        self._worker: threading.Thread | None = None
        self._subscribers: tuple[Subscription, ...] = ()
        self._subscribe_lock = threading.Lock()
        self._latest: PointBatch | None = None
        self._latest_at = 0.0
        self._batches = 0
        self._fresh = threading.Condition()
        self._waiters = 0
        self._pending: deque[TriggerEvent] = deque()
        self._publish_lock = threading.Lock()
        self._retry_at = 0.0
        self._retry_s = SINK_RETRY_S
        self.points_published = 0
        self.triggers_delivered = 0
        self.sink_failures = 0
        self.notify_errors = 0
        self.subscriber_drops = 0
        if background and trigger_sink is not None:
            self._worker = threading.Thread(
                target=self._persist, name="aacmm-triggers", daemon=True
            )
            self._worker.start()

    # -- consumers ---------------------------------------------------------------------------
    def latest(self) -> Point | None:
        batch = self._latest
        return None if batch is None else batch.point(-1)

    def latest_age_s(self) -> float | None:
        """How long ago (pipeline clock) the newest point was published; None before any."""
        return None if self._latest is None else self._clock() - self._latest_at

    def next_point(self, timeout_s: float, not_before: float | None = None) -> Point | None:
        """The newest point of the first batch published after this call (a frame received
        after it) whose newest sample was latched at or after host unix time ``not_before``,
        waiting at most ``timeout_s``; None if none came. Blocks: call it from a worker
        thread, not the event loop."""

        def fresh() -> bool:
            batch = self._latest
            if self._batches == start or batch is None:
                return False
            return not_before is None or float(batch.host_time[-1]) >= not_before

        with self._fresh:
            start = self._batches
            self._waiters += 1
            try:
                if not self._fresh.wait_for(fresh, timeout_s):
                    return None
            finally:
                self._waiters -= 1
            batch = self._latest
        return None if batch is None else batch.point(-1)

    def subscribe(
        self,
        notify: Callable[[], object] | None = None,
        max_points: int = 4096,
        wake_if: Callable[[Item], bool] | None = None,
    ) -> Subscription:
        """``notify()`` runs on the reader thread after a push, for every item or only those
        for which ``wake_if(item)`` holds (a slow consumer wakes when it has work): keep both
        tiny. Items are queued either way."""
        sub = Subscription(self, notify, max_points, wake_if)
        with self._subscribe_lock:
            self._subscribers = (*self._subscribers, sub)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._subscribe_lock:
            self._subscribers = tuple(s for s in self._subscribers if s is not sub)

    @property
    def subscriber_count(self) -> int:
        return len(self._subscribers)

    @property
    def pending_triggers(self) -> int:
        """Triggers waiting for the sink to accept them."""
        return len(self._pending)

    # -- producer (reader thread) --------------------------------------------------------------
    def publish_points(self, batch: PointBatch) -> None:
        self._latest, self._latest_at = batch, self._clock()
        self._batches += 1
        self.points_published += len(batch)
        if self._waiters:
            with self._fresh:
                self._fresh.notify_all()
        for sub in self._subscribers:
            self.subscriber_drops += sub._push(batch)

    def publish_button(self, change: ButtonChange) -> None:
        for sub in self._subscribers:
            sub._push(change)

    def publish_trigger(self, event: TriggerEvent) -> None:
        """Persist, then announce; behind any trigger still waiting for the sink."""
        with self._publish_lock:
            self._pending.append(event)
            due = len(self._pending) == 1 or self._clock() >= self._retry_at
        if due:
            self._offer()

    def service(self) -> None:
        """Offer waiting triggers to the sink again once their retry is due."""
        if self._pending and self._clock() >= self._retry_at:
            self._offer()

    def close(self, timeout: float = 10.0) -> None:
        """Stop the background sink thread once what is pending is stored (or fails again)."""
        self._closed = True
        self._work.set()
        if self._worker is not None:
            self._worker.join(timeout)

    def _offer(self) -> None:
        if self._worker is not None:
            self._work.set()
        else:
            self._flush()

    def _persist(self) -> None:
        """The background sink thread: store and announce as triggers come."""
        while True:
            wait = None if not self._pending else max(0.0, self._retry_at - self._clock())
            self._work.wait(wait)
            self._work.clear()
            if self._pending and self._clock() >= self._retry_at:
                self._flush()
            if self._closed:
                return

    def _flush(self) -> None:
        """Offer the waiting triggers to the sink in order, each outside the publish lock (the
        reader thread never waits for a commit); announce each once it is stored."""
        with self._flushing:
            while True:
                with self._publish_lock:
                    if not self._pending:
                        return
                    event = self._pending[0]
                if self._sink is not None:
                    try:
                        stored = self._sink(event)
                    except Exception:
                        with self._publish_lock:
                            self.sink_failures += 1
                            self._retry_at = self._clock() + self._retry_s
                            log.exception(
                                "storing probe trigger %d failed; %d trigger(s) held, retrying "
                                "in %.1f s",
                                event.event_id,
                                len(self._pending),
                                self._retry_s,
                            )
                            self._retry_s = min(2 * self._retry_s, SINK_RETRY_MAX_S)
                        return
                    if isinstance(stored, StoredAt):
                        event = dataclasses.replace(event, stored=stored)
                with self._publish_lock:
                    self._pending.popleft()
                    self._retry_s = SINK_RETRY_S
                    self.triggers_delivered += 1
                for sub in self._subscribers:
                    sub._push(event)
