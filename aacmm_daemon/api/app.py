"""The FastAPI application factory: every piece of state comes in through the `AppContext`."""

from __future__ import annotations

import dataclasses
from collections.abc import AsyncIterator, Mapping
from contextlib import asynccontextmanager
from typing import Any

import anyio
from fastapi import FastAPI
from fastapi.openapi.utils import get_openapi
from fastapi_offline import FastAPIOffline
from starlette.middleware.cors import CORSMiddleware

from aacmm_daemon import __version__
from aacmm_daemon.api import problems
from aacmm_daemon.api.browser_guard import BrowserGuard, OriginPolicy
from aacmm_daemon.api.context import AppContext
from aacmm_daemon.api.metrics import StatsSource, build_registry
from aacmm_daemon.api.models.points import WEBSOCKET_MESSAGES
from aacmm_daemon.api.models.sessions import ARTEFACT_SCHEMAS
from aacmm_daemon.api.read_limits import ReadBudget, ReadLimiter
from aacmm_daemon.api.request_bodies import WRITE_METHODS, RequestBodies
from aacmm_daemon.api.routes import (
    calibrations,
    console,
    device,
    emulator,
    guidance,
    health,
    parameters,
    probes,
    sessions,
    verifications,
)
from aacmm_daemon.api.security import WriteAuthorization
from aacmm_daemon.console import ConsoleAssets

DESCRIPTION = """\
Live compensated points, capture sessions, calibration and parameter-set versions of an
articulated-arm coordinate measuring machine. Millimetres and degrees everywhere.

On-site recalibration without a reference instrument: record sessions on artefacts (cones,
length bars, spheres: see POST /v1/sessions), calibrate from several of them at once
(POST /v1/calibrations with `session_ids`), and check the arm with the ASME B89.4.22 and
ISO 10360-12 tests before and after (POST /v1/verifications). After a probe change, activate
the probe from the library or calibrate its offset on one cone (/v1/probes).

Errors are RFC 9457 problem details (`application/problem+json`). When the daemon has an API
token, every POST, PATCH and DELETE needs `Authorization: Bearer <token>`; reads are open.
"""


def _pipeline_stats(context: AppContext) -> dict[str, Any]:
    pipeline = context.pipeline
    return {
        "points_published": pipeline.points_published,
        "triggers_delivered": pipeline.triggers_delivered,
        "sink_failures": pipeline.sink_failures,
        "notify_errors": pipeline.notify_errors,
        "subscriber_drops": pipeline.subscriber_drops,
        "subscribers": pipeline.subscriber_count,
        "pending_triggers": pipeline.pending_triggers,
        "active_parameter_set_id": context.parameters.active()[0],
    }


def _metric_sources(context: AppContext, budget: ReadBudget | None) -> Mapping[str, StatsSource]:
    def http() -> dict[str, int]:
        stats = {} if context.connections is None else context.connections.stats()
        if budget is not None:
            stats.update(reads_delayed=budget.delayed, reads_refused=budget.refused)
        return stats

    return {
        "http": http,
        "link": lambda: context.link.stats().to_dict(),
        "pipeline": lambda: _pipeline_stats(context),
        "store": context.store.stats,
        "capture": lambda: dataclasses.asdict(context.capture.stats()),
        "stream": context.streams.stats,
    }


WRITE_RESPONSES = {
    "413": "the request body is larger than the daemon's limit (max_body_bytes)",
    "415": "the request body is not JSON (send it with 'Content-Type: application/json')",
    "422": "the request is not valid (see `errors`): not JSON, NaN or Infinity, nested too "
    "deeply, or a field out of its range",
}
AUTH_RESPONSES = {
    "401": "no 'Authorization: Bearer <token>' header (the daemon has an API token)",
    "403": "the bearer token is not the daemon's",
}


def _problem_responses(operation: dict[str, Any], write: bool, token_required: bool) -> None:
    """Error responses are problem+json (FastAPI documents its own 422 body otherwise); every
    write may also be refused by the body check and, with a token, by the authorisation."""
    responses = operation.setdefault("responses", {})
    if write:
        for status, description in {
            **WRITE_RESPONSES,
            **(AUTH_RESPONSES if token_required else {}),
        }.items():
            responses.setdefault(status, {"description": description})
    problem = {"application/problem+json": {"schema": {"$ref": "#/components/schemas/Problem"}}}
    for status, response in responses.items():
        if status.isdigit() and int(status) >= 400:
            response["content"] = problem
            if status == "422" and response.get("description") == "Validation Error":
                response["description"] = WRITE_RESPONSES["422"]


def _openapi(app: FastAPI, token_required: bool) -> dict[str, Any]:
    """The schema, plus the stream messages (WebSocket and SSE carry no HTTP body model), the
    session artefacts (validated by kind, so not a body model of their own) and, when a token
    is set, the bearer requirement on every write operation."""
    if app.openapi_schema is None:
        schema = get_openapi(
            title=app.title, version=app.version, description=app.description, routes=app.routes
        )
        components = schema.setdefault("components", {}).setdefault("schemas", {})
        for model in (*WEBSOCKET_MESSAGES, *ARTEFACT_SCHEMAS):
            components[model.__name__] = model.model_json_schema(
                ref_template="#/components/schemas/{model}"
            )
        for name in ("HTTPValidationError", "ValidationError"):
            components.pop(name, None)
        if token_required:
            schema["components"]["securitySchemes"] = {
                "bearer": {
                    "type": "http",
                    "scheme": "bearer",
                    "description": "the daemon's API token (AACMM_API_TOKEN)",
                }
            }
        for operations in schema.get("paths", {}).values():
            for method, operation in operations.items():
                write = method.upper() in WRITE_METHODS
                _problem_responses(operation, write, token_required)
                if token_required and write:
                    operation["security"] = [{"bearer": []}]
        app.openapi_schema = schema
    return app.openapi_schema


def create_app(context: AppContext) -> FastAPI:
    """A new app serving `context`; two apps never share state."""

    @asynccontextmanager
    async def lifespan(app: FastAPI) -> AsyncIterator[None]:
        app.state.calibration_limiter = anyio.CapacityLimiter(1)
        yield
        context.streams.close_all()

    # The docs pages are served from the package, not a CDN: a shop-floor PC is often offline.
    app = FastAPIOffline(
        title="aacmm-daemon",
        version=__version__,
        description=DESCRIPTION,
        lifespan=lifespan,
    )
    app.state.context = context
    limit = context.read_limit
    budget = None if limit is None else ReadBudget(limit.rate_hz, limit.burst)
    app.state.metrics = build_registry(_metric_sources(context, budget))
    problems.install(app)
    for router in (
        device.router,
        sessions.router,
        calibrations.router,
        guidance.router,
        verifications.router,
        probes.router,
        parameters.router,
        emulator.build_router(include_in_schema=context.emulator is not None),
        health.router,
        console.build_router(ConsoleAssets()),
    ):
        app.include_router(router)
    token = context.security.api_token
    app.openapi = lambda: _openapi(app, token is not None)  # type: ignore[method-assign]
    # Outermost last: the browser guard refuses foreign hosts and origins first, CORS answers
    # preflights and decorates every response, auth runs before the body is read, the crash
    # guard sits outside the body check and the routes.
    app.add_middleware(RequestBodies, max_bytes=context.security.max_body_bytes)
    app.add_middleware(problems.CrashGuard)
    if token is not None:
        app.add_middleware(WriteAuthorization, token=token)
    if context.security.cors_origins:
        app.add_middleware(
            CORSMiddleware,
            allow_origins=list(context.security.cors_origins),
            allow_methods=["GET", "POST", "PATCH", "DELETE"],
            allow_headers=["Authorization", "Content-Type"],
        )
    if budget is not None and limit is not None:
        app.add_middleware(ReadLimiter, budget=budget, max_wait_s=limit.max_wait_s)
    policy = context.security
    app.add_middleware(
        BrowserGuard,
        policy=OriginPolicy.build(
            policy.listen_host,
            policy.allowed_hosts,
            (*policy.cors_origins, *policy.allowed_origins),
        ),
    )
    return app
