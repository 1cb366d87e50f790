"""Per-client stream queues on a real pipeline: decimation, drop-oldest, events never dropped."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path
from typing import Any

import numpy as np

from aacmm_daemon.api.streaming import MAX_BATCH_POINTS, Decimator, StreamHub
from aacmm_daemon.driver import PointBatch, PointPipeline, TriggerEvent
from aacmm_daemon.services import CaptureService
from aacmm_daemon.store import Store


def batch(
    first_us: int, count: int, period_us: int = 1000, xyz_mm: np.ndarray | None = None
) -> PointBatch:
    times = first_us + np.arange(count, dtype=np.int64) * period_us
    return PointBatch(
        1,
        np.arange(count, dtype=np.uint8),
        times,
        times / 1e6,
        np.zeros((count, 6), dtype=np.int64),
        np.zeros((count, 6)),
        np.column_stack([times, times, times]).astype(float) if xyz_mm is None else xyz_mm,
        np.zeros(count, dtype=np.uint16),
    )


def test_decimation_keeps_the_requested_rate_on_the_device_clock() -> None:
    times = list(range(0, 2_000_000, 1000))  # 2 s at 1 kHz
    kept = Decimator(30.0).select(times)
    assert len(kept) in (60, 61)
    assert Decimator(0.0).select(times) == list(range(len(times)))
    restarted = Decimator(10.0)
    assert restarted.select([5_000_000, 5_001_000]) == [0]
    assert restarted.select([0]) == [0]  # a new boot: the clock went back


def test_a_lagging_client_loses_its_oldest_points_never_a_trigger(tmp_path: Path) -> None:
    with Store(tmp_path / "store.sqlite3") as store:
        capture = CaptureService(store)
        pipeline = PointPipeline(trigger_sink=capture.record_trigger)
        hub = StreamHub(pipeline, max_points=50)
        session = store.create_session("fan-out")

        async def scenario() -> tuple[list[dict[str, object]], int, int]:
            async with hub.client(0.0) as lagging, hub.client(0.0) as keeping_up:
                kept: list[str] = []
                arrived = asyncio.Condition()

                async def read_all() -> None:
                    async for message in keeping_up.messages():
                        assert message is not None
                        kept.append(message.type)
                        async with arrived:
                            arrived.notify_all()

                reader = asyncio.create_task(read_all())
                async with asyncio.timeout(30):  # everything reaches the client that reads
                    for i in range(20):
                        pipeline.publish_points(batch(i * 10_000, 10))
                        async with arrived:  # it keeps up: each batch is read before the next
                            await arrived.wait_for(lambda i=i: len(kept) >= 10 * (i + 1))
                    point = batch(999_000, 1).point(0)
                    pipeline.publish_trigger(TriggerEvent(7, 42, point, False))
                    async with arrived:
                        await arrived.wait_for(lambda: "trigger" in kept)
                keeping_up.close()
                await reader
                received = []
                async for message in lagging.messages(keepalive_s=0.05):
                    if message is None:  # nothing more queued
                        break
                    received.append(json.loads(message.text))
                assert hub.stats()["clients"] == 2
                return received, lagging.dropped_points, kept.count("point")

        received, dropped, kept_points = asyncio.run(scenario())
        assert kept_points == 200
        points = [m for m in received if m["type"] == "point"]
        assert len(points) == 50 and dropped == 150
        assert [p["device_time_us"] for p in points] == list(range(150_000, 200_000, 1000))
        trigger = received[-1]
        assert trigger["type"] == "trigger" and trigger["event_id"] == 7
        assert trigger["session_id"] == session.id
        assert store.point(session.id, trigger["point_id"]) is not None
        assert hub.stats() == {"clients": 0, "dropped_points": 150, "unencodable_messages": 0}


def test_a_point_json_cannot_carry_is_counted_and_the_stream_goes_on(tmp_path: Path) -> None:
    """A parameter set that overflows gives infinite coordinates: JSON has no infinity, so the
    message is skipped (counted), and the next points still reach the client."""
    with Store(tmp_path / "store.sqlite3") as store:
        capture = CaptureService(store)
        pipeline = PointPipeline(trigger_sink=capture.record_trigger)
        hub = StreamHub(pipeline)
        overflowed = batch(0, 3, xyz_mm=np.array([[0.0, 0, 0], [np.inf, 0, np.nan], [1, 1, 1]]))

        async def scenario() -> list[int]:
            async with hub.client(0.0) as client:
                pipeline.publish_points(overflowed)
                pipeline.publish_points(batch(3000, 2))
                times = []
                async for message in client.messages(keepalive_s=0.05):
                    if message is None:
                        break
                    times.append(json.loads(message.text)["device_time_us"])
                return times

        assert asyncio.run(scenario()) == [0, 2000, 3000, 4000]
        assert hub.stats()["unencodable_messages"] == 1


def test_points_due_at_once_go_in_one_message_and_events_keep_their_place(
    tmp_path: Path,
) -> None:
    """A full-rate WebSocket client gets each run of due points as one "points" message, a
    lone point as a "point" message, and triggers alone, between the runs they came between.
    The sink waits for the commit here, so each trigger is queued where it was published (the
    daemon's does not: a trigger is queued once committed, behind the points read meanwhile)."""
    with Store(tmp_path / "store.sqlite3") as store:
        capture = CaptureService(store)
        pipeline = PointPipeline(trigger_sink=lambda event: capture.record_trigger(event).result())
        hub = StreamHub(pipeline)
        long_run = MAX_BATCH_POINTS + 1

        async def scenario() -> list[dict[str, Any]]:
            async with hub.client(0.0) as client:
                pipeline.publish_points(batch(0, 3))
                pipeline.publish_points(batch(3000, 2))
                pipeline.publish_trigger(TriggerEvent(7, 42, batch(4000, 1).point(0), False))
                pipeline.publish_points(batch(5000, 1))
                pipeline.publish_trigger(TriggerEvent(8, 42, batch(5000, 1).point(0), False))
                pipeline.publish_points(batch(6000, long_run))
                received = []
                async for message in client.messages(keepalive_s=0.05, batch=True):
                    if message is None:  # nothing more queued
                        break
                    received.append(json.loads(message.text))
                    assert received[-1]["type"] == message.type
                return received

        received = asyncio.run(scenario())
        assert [m["type"] for m in received] == [
            "points", "trigger", "point", "trigger", "points", "point"
        ]  # fmt: skip
        first, _, lone, _, full, rest = received
        assert [p["device_time_us"] for p in first["points"]] == [0, 1000, 2000, 3000, 4000]
        assert all(p["type"] == "point" for p in first["points"] + full["points"])
        assert set(first["points"][0]) == set(lone)  # each element is a point message
        assert [received[1]["event_id"], received[3]["event_id"]] == [7, 8]
        assert lone["device_time_us"] == 5000
        times = [p["device_time_us"] for p in full["points"]] + [rest["device_time_us"]]
        assert times == list(range(6000, 6000 + long_run * 1000, 1000))


def test_a_decimated_client_gets_single_points_and_sse_never_batches(tmp_path: Path) -> None:
    """One point due per drain stays a "point" message; without `batch` (Server-Sent Events)
    a backlog goes out point by point."""
    with Store(tmp_path / "store.sqlite3") as store:
        pipeline = PointPipeline(trigger_sink=CaptureService(store).record_trigger)
        hub = StreamHub(pipeline)

        async def scenario() -> tuple[list[str], list[str]]:
            async with hub.client(10.0) as slow, hub.client(0.0) as unbatched:
                pipeline.publish_points(batch(0, 50))  # 50 ms at 1 kHz: one point due at 10 Hz
                types: tuple[list[str], list[str]] = ([], [])
                for client, batched, seen in ((slow, True, types[0]), (unbatched, False, types[1])):
                    async for message in client.messages(keepalive_s=0.05, batch=batched):
                        if message is None:
                            break
                        seen.append(json.loads(message.text)["type"])
                return types

        slow, unbatched = asyncio.run(scenario())
        assert slow == ["point"] and unbatched == ["point"] * 50
