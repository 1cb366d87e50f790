"""PointPipeline: bounded subscriber queues, events never dropped, sink before announce."""

from __future__ import annotations

import threading
from concurrent.futures import Future
from pathlib import Path

import numpy as np
import pytest
from waiting import wait_for

from aacmm_daemon.driver import (
    ButtonChange,
    CompensationModel,
    Point,
    PointBatch,
    PointPipeline,
    StoredAt,
    TriggerEvent,
)
from aacmm_daemon.kinematics import ParameterSet, paper_truth
from aacmm_daemon.services import CaptureService
from aacmm_daemon.store import Store


def make_batch(first_seq: int, n: int, parameter_set_id: int = 0) -> PointBatch:
    seq = np.arange(first_seq, first_seq + n, dtype=np.int64)
    return PointBatch(
        parameter_set_id,
        seq,
        seq * 1000,
        seq.astype(float),
        np.tile(seq[:, None], (1, 6)).astype(np.uint32),
        np.tile(seq[:, None], (1, 6)).astype(float),
        np.tile(seq[:, None], (1, 3)).astype(float),
        np.zeros(n, dtype=np.uint16),
    )


def make_trigger(event_id: int) -> TriggerEvent:
    point = make_batch(event_id, 1).point(0)
    return TriggerEvent(event_id=event_id, boot_id=7, point=point, replayed=False)


def live_seqs(items: list) -> list[int]:
    return [int(s) for item in items if isinstance(item, PointBatch) for s in item.seq]


def test_latest_is_the_newest_point() -> None:
    pipeline = PointPipeline()
    assert pipeline.latest() is None
    pipeline.publish_points(make_batch(0, 5))
    pipeline.publish_points(make_batch(5, 3))
    latest = pipeline.latest()
    assert isinstance(latest, Point)
    assert latest.seq == 7
    assert latest.q_deg == (7.0,) * 6


def test_slow_subscriber_loses_its_oldest_live_points_counted() -> None:
    pipeline = PointPipeline()
    slow = pipeline.subscribe(max_points=10)
    fast = pipeline.subscribe(max_points=1000)
    for k in range(5):
        pipeline.publish_points(make_batch(4 * k, 4))
    assert slow.queued_points == 10
    assert live_seqs(slow.drain()) == list(range(10, 20))
    assert slow.dropped_points == 10
    assert live_seqs(fast.drain()) == list(range(20))
    assert fast.dropped_points == 0
    assert pipeline.subscriber_drops == 10
    assert slow.queued_points == 0


def test_a_batch_larger_than_the_queue_keeps_its_newest_points() -> None:
    pipeline = PointPipeline()
    sub = pipeline.subscribe(max_points=3)
    pipeline.publish_points(make_batch(0, 8))
    assert live_seqs(sub.drain()) == [5, 6, 7]
    assert sub.dropped_points == 5


def test_events_are_never_dropped_and_keep_arrival_order() -> None:
    pipeline = PointPipeline()
    sub = pipeline.subscribe(max_points=5)
    expected_events = []
    for k in range(50):
        pipeline.publish_points(make_batch(10 * k, 10))
        if k % 7 == 0:
            trigger = make_trigger(k)
            pipeline.publish_trigger(trigger)
            expected_events.append(trigger)
        if k % 11 == 0:
            change = ButtonChange(k, float(k), buttons=k & 1, changed=1)
            pipeline.publish_button(change)
            expected_events.append(change)
    items = sub.drain()
    events = [item for item in items if not isinstance(item, PointBatch)]
    assert events == expected_events
    assert live_seqs(items) == list(range(495, 500))
    assert sub.queued_points == 0


def test_trigger_reaches_the_sink_before_any_subscriber() -> None:
    seen_at_sink: list[tuple[int, int]] = []
    pipeline = PointPipeline(
        trigger_sink=lambda event: seen_at_sink.append((event.event_id, len(sub.drain())))
    )
    sub = pipeline.subscribe()
    pipeline.publish_trigger(make_trigger(1))
    assert seen_at_sink == [(1, 0)]
    assert [item.event_id for item in sub.drain()] == [1]
    assert pipeline.triggers_delivered == 1


def test_a_failing_sink_holds_triggers_in_order_and_retries_later() -> None:
    now = [0.0]
    stored: list[int] = []
    failures = [2]

    def sink(event: TriggerEvent) -> None:
        if failures[0]:
            failures[0] -= 1
            raise OSError("disk full")
        stored.append(event.event_id)

    pipeline = PointPipeline(trigger_sink=sink, clock=lambda: now[0])
    sub = pipeline.subscribe()
    pipeline.publish_trigger(make_trigger(1))
    pipeline.publish_trigger(make_trigger(2))
    assert stored == [] and sub.drain() == []
    assert pipeline.pending_triggers == 2 and pipeline.sink_failures == 1
    pipeline.service()
    assert pipeline.sink_failures == 1, "no retry before the retry time"
    now[0] = 1.0
    pipeline.service()
    assert pipeline.sink_failures == 2 and stored == []
    now[0] = 10.0
    pipeline.service()
    assert stored == [1, 2]
    assert [item.event_id for item in sub.drain()] == [1, 2]
    assert pipeline.pending_triggers == 0 and pipeline.triggers_delivered == 2


def test_a_future_sink_holds_each_trigger_until_its_commit_and_keeps_the_order() -> None:
    """The daemon's sink answers with a Future (done on the store's writer thread): nothing is
    announced before it is done, one trigger is with the sink at a time, and where it was
    stored travels with the event."""
    offered: list[tuple[int, Future[StoredAt | None]]] = []

    def sink(event: TriggerEvent) -> Future[StoredAt | None]:
        offered.append((event.event_id, Future()))
        return offered[-1][1]

    pipeline = PointPipeline(trigger_sink=sink)
    sub = pipeline.subscribe()
    pipeline.publish_trigger(make_trigger(1))
    pipeline.publish_trigger(make_trigger(2))
    assert [event_id for event_id, _ in offered] == [1], "the second waits for the first"
    assert sub.drain() == [] and pipeline.pending_triggers == 2
    done = threading.Thread(target=offered[0][1].set_result, args=(StoredAt(3, 9),))
    done.start()
    done.join()
    assert [(e.event_id, e.stored) for e in sub.drain()] == [(1, StoredAt(3, 9))]
    assert [event_id for event_id, _ in offered] == [1, 2]
    offered[1][1].set_result(None)
    assert [(e.event_id, e.stored) for e in sub.drain()] == [(2, None)]
    assert pipeline.pending_triggers == 0 and pipeline.triggers_delivered == 2
    assert pipeline.close(timeout=5.0)


def test_a_failed_future_holds_the_triggers_and_the_retry_offers_them_again() -> None:
    now = [0.0]
    offered: list[Future[StoredAt | None]] = []

    def sink(event: TriggerEvent) -> Future[StoredAt | None]:
        offered.append(Future())
        return offered[-1]

    pipeline = PointPipeline(trigger_sink=sink, clock=lambda: now[0])
    sub = pipeline.subscribe()
    pipeline.publish_trigger(make_trigger(1))
    pipeline.publish_trigger(make_trigger(2))
    offered[0].set_exception(OSError("disk full"))
    assert pipeline.sink_failures == 1 and pipeline.pending_triggers == 2
    pipeline.service()
    assert len(offered) == 1, "no retry before the retry time"
    now[0] = 1.0
    pipeline.service()
    assert len(offered) == 2
    offered[1].set_result(None)
    offered[2].set_result(None)
    assert [e.event_id for e in sub.drain()] == [1, 2]
    assert pipeline.pending_triggers == 0


def test_answers_that_come_at_once_do_not_recurse() -> None:
    """Thousands of held triggers offered to a sink whose Futures are already done (and to one
    that answers at once) go through one loop, not one stack frame each."""
    for answer in (lambda: _done(StoredAt(None, None)), lambda: None):
        pipeline = PointPipeline(trigger_sink=lambda event, answer=answer: answer())
        sub = pipeline.subscribe()
        for event_id in range(1, 5001):
            pipeline._pending.append(make_trigger(event_id))
        pipeline.service()
        assert [e.event_id for e in sub.drain()] == list(range(1, 5001))


def _done(stored: StoredAt) -> Future[StoredAt | None]:
    future: Future[StoredAt | None] = Future()
    future.set_result(stored)
    return future


def test_triggers_a_full_store_refuses_are_stored_by_the_retry_timer_in_order(
    tmp_path: Path,
) -> None:
    """The daemon's wiring on a real store: commits fail once the database may not grow (as on
    a full disk); the triggers are held, and once it may grow again the retry timer stores and
    announces every one, once and in order, without the reader thread calling service()."""
    with Store(tmp_path / "store.sqlite3") as store:
        session = store.create_session("full disk")
        capture = CaptureService(store)
        pipeline = PointPipeline(trigger_sink=capture.record_trigger)
        sub = pipeline.subscribe()
        pages = store._db.read(lambda conn: conn.execute("PRAGMA page_count").fetchone()[0])
        _limit_pages(store, pages)
        for event_id in range(1, 101):
            pipeline.publish_trigger(make_trigger(event_id))
        wait_for(lambda: pipeline.sink_failures >= 1, 30.0, "a commit refused")
        assert pipeline.pending_triggers > 0
        _limit_pages(store, 1 << 30)
        wait_for(lambda: pipeline.triggers_delivered == 100, 60.0, "every trigger stored")
        announced = [item for item in sub.drain() if isinstance(item, TriggerEvent)]
        assert [e.event_id for e in announced] == list(range(1, 101))
        stored = store.points(session.id)
        assert stored is not None and [p.event_id for p in stored] == list(range(1, 101))
        assert [e.stored.point_id for e in announced if e.stored] == [p.id for p in stored]
        assert pipeline.close(timeout=30.0)


def _limit_pages(store: Store, pages: int) -> None:
    """SQLite's own size limit gives the same SQLITE_FULL as a full disk."""
    store._db.write(lambda conn: conn.execute(f"PRAGMA max_page_count = {pages}").fetchone())


def test_close_waits_for_the_trigger_with_the_sink() -> None:
    answer: Future[StoredAt | None] = Future()
    pipeline = PointPipeline(trigger_sink=lambda event: answer)
    pipeline.publish_trigger(make_trigger(1))
    assert not pipeline.close(timeout=0.05), "still with the sink"
    closing = threading.Thread(target=pipeline.close, kwargs={"timeout": 30.0})
    closing.start()
    answer.set_result(None)
    closing.join()
    assert pipeline.triggers_delivered == 1


def test_a_subscriber_that_never_drains_does_not_block_or_grow() -> None:
    pipeline = PointPipeline()
    stuck = pipeline.subscribe(max_points=100)
    calls = []
    lively = pipeline.subscribe(notify=lambda: calls.append(1), max_points=100_000)
    draining = threading.Event()
    received: list[int] = []

    def consumer() -> None:
        while not draining.is_set():
            received.extend(live_seqs(lively.drain()))
        received.extend(live_seqs(lively.drain()))

    thread = threading.Thread(target=consumer)
    thread.start()
    for k in range(2000):
        pipeline.publish_points(make_batch(5 * k, 5))
    draining.set()
    thread.join()
    assert received == list(range(10_000))
    assert stuck.queued_points == 100
    assert stuck.dropped_points == 9_900
    assert len(calls) == 2000


def test_a_failing_notify_is_counted_and_does_not_stop_publishing() -> None:
    pipeline = PointPipeline()

    def broken() -> None:
        raise RuntimeError("event loop closed")

    sub = pipeline.subscribe(notify=broken)
    pipeline.publish_points(make_batch(0, 2))
    pipeline.publish_trigger(make_trigger(1))
    assert pipeline.notify_errors == 2
    assert len(sub.drain()) == 2


def test_closed_subscription_gets_nothing_more() -> None:
    pipeline = PointPipeline()
    sub = pipeline.subscribe()
    sub.close()
    pipeline.publish_points(make_batch(0, 2))
    assert sub.drain() == [] and pipeline.subscriber_count == 0


def test_parameter_swap_is_one_reference() -> None:
    holder = CompensationModel()
    assert holder.parameters[0] == 0
    assert holder.parameters[1] == ParameterSet.nominal()
    truth = paper_truth()
    holder.set(5, truth)
    active = holder.active
    assert holder.parameters == (5, truth)
    assert active.parameter_set_id == 5 and active.model.parameters is truth
    with pytest.raises(TypeError):
        holder.set(6, {"a_mm": []})


def test_point_batch_is_read_only_and_sliceable() -> None:
    batch = make_batch(0, 6, parameter_set_id=3)
    with pytest.raises(ValueError):
        batch.xyz_mm[0, 0] = 1.0
    part = batch[2:4]
    assert len(part) == 2 and part.parameter_set_id == 3
    assert [p.seq for p in part.points()] == [2, 3]
    assert part.to_dicts() == [p.to_dict() for p in part.points()]
    with pytest.raises(TypeError):
        batch[0]


def test_a_subscription_must_hold_a_point() -> None:
    with pytest.raises(ValueError, match="at least one point"):
        PointPipeline().subscribe(max_points=0)
