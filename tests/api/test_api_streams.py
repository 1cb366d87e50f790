"""Live streams: every probe trigger reaches the open session and each client exactly once.

Nothing here counts messages in a wall-clock window: a test waits (with a generous timeout)
for what it expects, and the rate of a stream is checked on the device clock, which the load
of the machine cannot stretch.
"""

from __future__ import annotations

import asyncio
import json
import threading
from collections.abc import Callable
from typing import Any

import httpx
import websockets
from api_helpers import RunningDaemon, move_to, stream_items

from aacmm_daemon.api.streaming import MAX_BATCH_POINTS

TRIGGERS = 5
TIMEOUT_S = 30.0
"""How long a test waits for what must come: generous, so a loaded machine only slows it."""


async def receive_until(
    ws: Any, done: Callable[[list[dict[str, Any]]], bool], timeout_s: float = TIMEOUT_S
) -> list[dict[str, Any]]:
    """Messages until ``done(messages so far)``, a "points" message counting as its points;
    fails after ``timeout_s``."""
    messages: list[dict[str, Any]] = []
    async with asyncio.timeout(timeout_s):
        while not done(messages):
            messages.extend(stream_items(json.loads(await ws.recv())))
    return messages


def of_type(messages: list[dict[str, Any]], kind: str) -> list[dict[str, Any]]:
    return [m for m in messages if m["type"] == kind]


def assert_spaced(points: list[dict[str, Any]], rate_hz: float) -> None:
    """Decimation on the device clock: the k-th point after the first is at least k periods on
    (each point is due one period after the previous one's due time, or later)."""
    period_us = 1e6 / rate_hz
    times = [p["device_time_us"] for p in points]
    for k in range(1, len(times)):
        assert times[k] - times[0] >= k * period_us, (k, times)


def sse_triggers(
    emulated: RunningDaemon, expected: int, subscribed: threading.Event
) -> list[dict[str, Any]]:
    found: list[dict[str, Any]] = []
    with (
        httpx.Client(base_url=emulated.base_url, timeout=TIMEOUT_S) as client,
        client.stream("GET", "/v1/points/events", params={"rate_hz": 2}) as response,
    ):
        assert response.headers["content-type"].startswith("text/event-stream")
        event = None
        for line in response.iter_lines():
            if line.startswith(": aacmm-daemon"):
                subscribed.set()  # the first comment comes once the subscription exists
            elif line.startswith("event: "):
                event = line.removeprefix("event: ")
            elif line.startswith("data: ") and event == "trigger":
                found.append(json.loads(line.removeprefix("data: ")))
            if len(found) >= expected:
                break
    return found


def test_each_trigger_reaches_the_session_and_the_stream_once(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    move_to(http, [5, -30, 45, 10, 60, -20])
    session_id = http.post("/v1/sessions", json={"name": "triggers"}).json()["id"]

    async def scenario() -> tuple[list[int], list[dict[str, Any]]]:
        uri = f"{emulated.ws_url}/v1/points/stream?rate_hz=20"
        async with websockets.connect(uri) as ws:
            first = await receive_until(ws, lambda ms: bool(of_type(ms, "point")))
            async with httpx.AsyncClient(base_url=emulated.base_url) as client:
                ids = []
                for _ in range(TRIGGERS):
                    response = await client.post("/v1/emulator/trigger")
                    assert response.status_code == 200
                    ids.append(response.json()["event_id"])

            def done(ms: list[dict[str, Any]]) -> bool:
                return len(of_type(ms, "trigger")) >= TRIGGERS and len(of_type(ms, "point")) >= 10

            rest = await receive_until(ws, done)
        return ids, first + rest

    ids, messages = asyncio.run(scenario())
    triggers = of_type(messages, "trigger")
    assert sorted(m["event_id"] for m in triggers) == sorted(ids)
    assert_spaced(of_type(messages, "point"), 20.0)

    points = http.get(f"/v1/sessions/{session_id}/points").json()["points"]
    stored = [p for p in points if p["source"] == "trigger"]
    assert sorted(p["event_id"] for p in stored) == sorted(ids)
    by_id = {p["id"]: p for p in stored}
    for message in triggers:
        assert message["session_id"] == session_id
        point = by_id[message["point_id"]]  # stored before it was announced
        assert point["event_id"] == message["event_id"]
        assert point["q_deg"] == message["q_deg"] and point["x_mm"] == message["x_mm"]
        assert point["counts"] == message["counts"] and message["flags"] & 1


def test_server_sent_events_carry_the_same_trigger_messages(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    http.post("/v1/sessions", json={"name": "sse"})
    result: list[dict[str, Any]] = []
    subscribed = threading.Event()

    async def scenario() -> None:
        listener = asyncio.create_task(asyncio.to_thread(sse_triggers, emulated, 2, subscribed))
        assert await asyncio.to_thread(subscribed.wait, TIMEOUT_S)
        async with httpx.AsyncClient(base_url=emulated.base_url) as client:
            ids = [(await client.post("/v1/emulator/trigger")).json()["event_id"] for _ in "ab"]
        result.extend(await asyncio.wait_for(listener, TIMEOUT_S))
        assert [m["event_id"] for m in result] == ids

    asyncio.run(scenario())
    assert all(m["type"] == "trigger" and m["point_id"] is not None for m in result)


READER_POINTS = 2000
"""Points the reading client must get after the trigger: two seconds of the arm's stream,
many times what the stuck client's socket buffers hold."""


def test_a_client_that_does_not_read_holds_up_nobody(
    emulated: RunningDaemon, http: httpx.Client
) -> None:
    async def scenario() -> list[dict[str, Any]]:
        base = f"{emulated.ws_url}/v1/points/stream"
        async with (
            websockets.connect(f"{base}?rate_hz=0", max_queue=1, close_timeout=0.2) as stuck,
            websockets.connect(f"{base}?rate_hz=0") as reader,
        ):
            await receive_until(stuck, bool)  # subscribed; it reads nothing more
            await receive_until(reader, bool)
            async with httpx.AsyncClient(base_url=emulated.base_url) as client:
                await client.post("/v1/emulator/trigger")

            def done(ms: list[dict[str, Any]]) -> bool:
                return bool(of_type(ms, "trigger")) and len(ms) > READER_POINTS

            return await receive_until(reader, done)

    messages = asyncio.run(scenario())
    assert len(of_type(messages, "trigger")) == 1
    points = of_type(messages, "point")
    times = [p["device_time_us"] for p in points]
    assert times == sorted(times) and len(points) >= READER_POINTS


def test_a_full_rate_client_gets_every_point_in_order_batched_or_not(
    emulated: RunningDaemon,
) -> None:
    """Over the real WebSocket a full-rate client's "points" messages hold point messages of
    the same fields as a lone "point", in device-clock order, and the trigger comes alone."""

    async def scenario() -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
        base = f"{emulated.ws_url}/v1/points/stream"
        async with (
            websockets.connect(f"{base}?rate_hz=0") as full,
            websockets.connect(base) as slow,
        ):
            single = await receive_until(slow, lambda ms: bool(of_type(ms, "point")))
            raw: list[dict[str, Any]] = [json.loads(await full.recv())]
            async with httpx.AsyncClient(base_url=emulated.base_url) as client:
                assert (await client.post("/v1/emulator/trigger")).status_code == 200
            async with asyncio.timeout(TIMEOUT_S):
                while not any(m["type"] == "trigger" for m in raw) or len(raw) < 50:
                    raw.append(json.loads(await full.recv()))
        return raw, single

    raw, single = asyncio.run(scenario())
    assert {m["type"] for m in raw} <= {"point", "points", "trigger"}
    fields = set(of_type(single, "point")[0])
    for message in of_type(raw, "points"):
        assert 2 <= len(message["points"]) <= MAX_BATCH_POINTS
        assert all(p["type"] == "point" and set(p) == fields for p in message["points"])
    items = [item for m in raw for item in stream_items(m)]
    times = [p["device_time_us"] for p in of_type(items, "point")]
    assert times == sorted(times) and len(set(times)) == len(times)
    assert len(of_type(items, "trigger")) == 1


def test_stream_rate_is_validated(emulated: RunningDaemon) -> None:
    """A bad query is refused at the handshake with the 422 problem HTTP gives, not a 403."""

    async def refusal(query: str) -> tuple[int, dict[str, Any]]:
        uri = f"{emulated.ws_url}/v1/points/stream?{query}"
        try:
            async with websockets.connect(uri) as ws:
                await ws.recv()
        except websockets.InvalidStatus as refused:
            response = refused.response
            assert response.headers["content-type"] == "application/problem+json"
            return response.status_code, json.loads(response.body)
        raise AssertionError(f"{query} was accepted")

    for query, field in (
        ("rate_hz=-1", "query.rate_hz"),
        ("rate_hz=NaN", "query.rate_hz"),
        ("rate_hz=abc", "query.rate_hz"),
        ("rate_hz=1e400", "query.rate_hz"),
    ):
        status, problem = asyncio.run(refusal(query))
        assert status == 422 and problem["status"] == 422, problem
        assert [e["field"] for e in problem["errors"]] == [field], problem
    status, problem = asyncio.run(refusal("rate_hz=NaN"))
    assert "finite" in problem["detail"], problem
