"""Liveness and Prometheus metrics (outside /v1: they describe the process, not the arm).

/healthz reads only memory and is async, so a liveness probe is answered on the event loop
itself; /metrics reads every component's counters and runs in the thread pool.
"""

from __future__ import annotations

import time

from fastapi import APIRouter, Request
from fastapi.responses import Response
from prometheus_client import CONTENT_TYPE_LATEST, generate_latest

from aacmm_daemon import __version__
from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.health import Health

router = APIRouter(tags=["health"])


@router.get("/healthz", response_model=Health)
async def healthz(context: Context) -> object:
    """The API is up (200 even while the arm is unplugged: see `connected`, or the store
    cannot write: see `store`)."""
    store = context.store.state()
    return {
        "status": "ok" if store == "ok" else "degraded",
        "store": store,
        "version": __version__,
        "connected": context.link.stats().connected,
        "reader_alive": context.reader_alive(),
        "uptime_s": time.time() - context.started,
    }


@router.get(
    "/metrics",
    response_class=Response,
    responses={200: {"content": {CONTENT_TYPE_LATEST: {}}, "description": "Prometheus text"}},
)
def metrics(request: Request) -> Response:
    """Link, pipeline, store, capture and stream counters in the Prometheus text format."""
    return Response(generate_latest(request.app.state.metrics), media_type=CONTENT_TYPE_LATEST)
