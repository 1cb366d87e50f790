"""The arm's link and live points: latest point, WebSocket stream, Server-Sent Events.

These routes read only memory (the link's counters, the pipeline's newest point), so they are
async and answer on the event loop without a hop to the thread pool; routes that touch the
store are plain functions, which FastAPI runs in its thread pool.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator
from typing import Annotated

import anyio
from fastapi import APIRouter, Query, WebSocket, WebSocketDisconnect
from fastapi.responses import StreamingResponse

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.points import STREAM_MESSAGES, DeviceStatus, LatestPoint
from aacmm_daemon.api.problems import Problem
from aacmm_daemon.api.streaming import DEFAULT_RATE_HZ, MAX_RATE_HZ, ClientStream
from aacmm_daemon.driver import LinkState
from aacmm_daemon.services import NoLivePointError, NotFoundError
from aacmm_daemon.services.capture import LIVE_WITHIN_S

router = APIRouter(prefix="/v1", tags=["device"])

SSE_KEEPALIVE_S = 15.0
RateHz = Annotated[
    float,
    Query(
        ge=0,
        le=MAX_RATE_HZ,
        allow_inf_nan=False,
        description="live points per second for this client (0: every point the arm sends); "
        "probe triggers and button changes are always sent at once",
    ),
]


@router.get("/device", response_model=DeviceStatus)
async def device(context: Context) -> object:
    """Link state and counters (accumulated since the daemon started)."""
    active_id, _ = context.parameters.active()
    return {
        **context.link.stats().to_dict(),
        "mode": "emulator" if context.emulator is not None else "serial",
        "url": context.url,
        "active_parameter_set_id": active_id,
        "temperature": context.link.model.temperatures.state().to_dict(),
    }


@router.get(
    "/points/latest",
    response_model=LatestPoint,
    responses={
        404: {"model": Problem, "description": "no point received yet"},
        503: {"model": Problem, "description": "the active parameter set gives no finite point"},
    },
)
async def latest(context: Context) -> object:
    """The newest compensated point (mm, in the arm's base frame) and the joint angles
    (degrees) it was computed from; `stale` when the arm is not streaming or no frame came
    for 0.5 s, `age_ms` since its frame was received."""
    pipeline = context.pipeline
    point, age_s = pipeline.latest(), pipeline.latest_age_s()
    if point is None or age_s is None:
        raise NotFoundError("no point has been received from the arm yet")
    if not all(math.isfinite(v) for v in (point.x_mm, point.y_mm, point.z_mm)):
        raise NoLivePointError(
            f"parameter set {point.parameter_set_id} computes no finite point at this pose: "
            "activate another parameter set"
        )
    readings = context.link.model.temperatures.readings
    stale = context.link.state is not LinkState.STREAMING or age_s > LIVE_WITHIN_S
    return {
        **point.to_dict(),
        "temperatures_c": None if readings is None else list(readings),
        "stale": stale,
        "age_ms": round(age_s * 1e3, 3),
    }


@router.websocket("/points/stream")
async def stream(websocket: WebSocket, context: Context, rate_hz: RateHz = DEFAULT_RATE_HZ) -> None:
    """Live points and probe-trigger events as JSON text messages with a "type" field:
    "point" (decimated to `rate_hz`), "points" (several points due at once, in order, each
    as a "point" message), "trigger" (every probe trigger, with the session and point it was
    stored as) and "button"; schemas PointMessage, PointsMessage, TriggerMessage and
    ButtonMessage in the OpenAPI components."""
    await websocket.accept()
    async with context.streams.client(rate_hz) as client, anyio.create_task_group() as tasks:
        tasks.start_soon(_forward, websocket, client, tasks.cancel_scope)
        await _until_disconnect(websocket)
        tasks.cancel_scope.cancel()


async def _forward(websocket: WebSocket, client: ClientStream, scope: anyio.CancelScope) -> None:
    try:
        async for message in client.messages(batch=True):
            if message is not None:
                await websocket.send_text(message.text)
        await websocket.close(code=1001)
    except (WebSocketDisconnect, RuntimeError, OSError):
        pass
    scope.cancel()


async def _until_disconnect(websocket: WebSocket) -> None:
    """Clients send nothing we need; reading notices when they go away."""
    try:
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
    except (WebSocketDisconnect, RuntimeError):
        return


@router.get(
    "/points/events",
    response_class=StreamingResponse,
    responses={
        200: {
            "description": "text/event-stream: one event per message, the event name being the "
            "message type (point, trigger, button) and the data the same JSON as on the "
            "WebSocket; a comment line every 15 s keeps idle connections open",
            "content": {
                "text/event-stream": {
                    "schema": {
                        "oneOf": [
                            {"$ref": f"#/components/schemas/{message.__name__}"}
                            for message in STREAM_MESSAGES
                        ]
                    }
                }
            },
        }
    },
)
async def events(context: Context, rate_hz: RateHz = DEFAULT_RATE_HZ) -> StreamingResponse:
    """The WebSocket stream's messages as Server-Sent Events, for clients without WebSocket."""

    # Subscribed when the body starts and unsubscribed when it ends, so a client that goes
    # away before the first byte leaves nothing subscribed.
    async def body() -> AsyncIterator[str]:
        async with context.streams.client(rate_hz) as client:
            yield ": aacmm-daemon live points\n\n"
            async for message in client.messages(keepalive_s=SSE_KEEPALIVE_S):
                if message is None:
                    yield ": keepalive\n\n"
                else:
                    yield f"event: {message.type}\ndata: {message.text}\n\n"

    return StreamingResponse(
        body(),
        media_type="text/event-stream",
        headers={"Cache-Control": "no-cache", "X-Accel-Buffering": "no"},
    )
