"""Where compensated points go: the latest point, subscribers' bounded queues, the trigger sink.

The reader thread publishes; the API's event loop drains. Publishing never blocks on a
subscriber: a subscriber that falls behind loses its oldest live points (counted), never an
event. A probe trigger reaches persistence before anyone is told about it, and where it was
stored (what the sink returns) travels with it; if persistence fails the trigger waits, in
order, and is offered again later. One trigger is with the sink at a time, so triggers are
stored and announced in the order they were published.
"""

from __future__ import annotations

import dataclasses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import Future

from aacmm_daemon.driver.points import ButtonChange, Point, PointBatch, StoredAt, TriggerEvent

log = logging.getLogger(__name__)

Item = PointBatch | TriggerEvent | ButtonChange
TriggerSink = Callable[[TriggerEvent], "StoredAt | Future[StoredAt | None] | None"]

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
    ) -> None:
        """A sink that answers at once runs on the publishing thread; one that answers with a
        Future (the daemon's: the store's writer completes it after the commit) lets the
        reader thread go on, and the trigger is announced from the thread that completes it."""
        self._sink = trigger_sink
        self._clock = clock
        self._lock = threading.Lock()
        self._chain = threading.Lock()
        self._settled_cv = threading.Condition()
        self._runner: int | None = None
        self._again = False
        self._offered: TriggerEvent | None = None
        self._answer: _Answer | None = None
        self._timer: threading.Timer | None = None
        self._closed = False
        self._subscribers: tuple[Subscription, ...] = ()
        self._subscribe_lock = threading.Lock()
        self._latest: PointBatch | None = None
        self._latest_at = 0.0
        self._batches = 0
        self._fresh = threading.Condition()
        self._waiters = 0
        self._pending: deque[TriggerEvent] = deque()
        self._retry_at = 0.0
        self._retry_s = SINK_RETRY_S
        self.points_published = 0
        self.triggers_delivered = 0
        self.sink_failures = 0
        self.notify_errors = 0
        self.subscriber_drops = 0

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
        with self._lock:
            self._pending.append(event)
        self._advance()

    def service(self) -> None:
        """Offer waiting triggers to the sink again once their retry is due (the retry timer
        does too; this takes its turn behind a chain already running, so when it returns, what
        was due has been offered)."""
        if self._pending:
            self._advance()

    def close(self, timeout: float = 10.0) -> bool:
        """Let the trigger with the sink settle (and those behind it, unless one fails), with
        no retry after this; False if it was still unsettled after ``timeout`` seconds."""
        with self._lock:
            self._closed = True
            timer, self._timer = self._timer, None
        if timer is not None:
            timer.cancel()

        def settled() -> bool:
            return self._offered is None and (not self._pending or self._clock() < self._retry_at)

        with self._settled_cv:
            return self._settled_cv.wait_for(settled, timeout)

    def _advance(self) -> None:
        """Run the trigger chain until it waits for the sink. One thread runs it at a time
        (another waits its turn: a step never blocks on I/O unless the sink itself does); an
        answer that comes on the running thread (a sink answering at once, a Future already
        done) is taken up by the same loop, not by recursion."""
        me = threading.get_ident()
        with self._lock:
            if self._runner == me:
                self._again = True
                return
        with self._chain:
            with self._lock:
                self._runner, self._again = me, True
            try:
                while True:
                    with self._lock:
                        if not self._again:
                            return
                        self._again = False
                    self._step()
            finally:
                with self._lock:
                    self._runner = None

    def _step(self) -> None:
        """Take up the sink's answer, if one came, then offer the oldest waiting trigger."""
        with self._lock:
            answer, self._answer = self._answer, None
            event = self._offered
        if answer is not None and event is not None:
            self._settle(event, answer)
        with self._lock:
            if self._offered is not None or not self._pending or self._clock() < self._retry_at:
                return
            event = self._offered = self._pending[0]
        try:
            outcome = None if self._sink is None else self._sink(event)
        except Exception as exc:
            self._settle(event, _Answer(None, exc))
            return
        if isinstance(outcome, Future):
            outcome.add_done_callback(self._answered)
            return
        self._settle(event, _Answer(outcome))
        with self._lock:
            self._again = True

    def _answered(self, future: Future[StoredAt | None]) -> None:
        """A Future sink's answer, on whichever thread completed it (the store's writer)."""
        error = future.exception()
        answer = _Answer(None if error is not None else future.result(), error)
        with self._lock:
            self._answer = answer
        self._advance()

    def _settle(self, event: TriggerEvent, answer: _Answer) -> None:
        """Announce a stored trigger, or hold it (and those behind it) for a later retry."""
        if answer.error is not None:
            with self._lock:
                self._offered = None
                self.sink_failures += 1
                self._retry_at = self._clock() + self._retry_s
                delay, self._retry_s = self._retry_s, min(2 * self._retry_s, SINK_RETRY_MAX_S)
                if self._timer is not None:
                    self._timer.cancel()
                self._timer = None
                if not self._closed:
                    self._timer = threading.Timer(delay, self._advance)
                    self._timer.daemon = True
                    self._timer.start()
                held = len(self._pending)
            log.error(
                "storing probe trigger %d failed; %d trigger(s) held, retrying in %.1f s",
                event.event_id,
                held,
                delay,
                exc_info=answer.error,
            )
            self._notify_settled()
            return
        if isinstance(answer.stored, StoredAt):
            event = dataclasses.replace(event, stored=answer.stored)
        for sub in self._subscribers:
            sub._push(event)
        with self._lock:
            self._pending.popleft()
            self._offered = None
            self._retry_s = SINK_RETRY_S
            self.triggers_delivered += 1
        self._notify_settled()

    def _notify_settled(self) -> None:
        with self._settled_cv:
            self._settled_cv.notify_all()


@dataclasses.dataclass(frozen=True)
class _Answer:
    """What the sink said about the offered trigger: where it was stored, or why not."""

    stored: StoredAt | None
    error: BaseException | None = None
