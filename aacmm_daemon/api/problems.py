"""RFC 9457 problem details for every error the API can give, including crashes.

Each error becomes `application/problem+json` with `type`, `title`, `status` and a `detail`
written for the technician; validation errors add `errors`, one entry per offending field.
Domain and store exceptions are mapped here, in one table, so routes just raise.
"""

from __future__ import annotations

import json
import logging
from http import HTTPStatus
from typing import Any

from fastapi import FastAPI, Request, WebSocket
from fastapi.exceptions import RequestValidationError, WebSocketRequestValidationError
from fastapi.responses import JSONResponse
from pydantic import Field
from starlette.exceptions import HTTPException as StarletteHTTPException
from starlette.routing import Match
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from aacmm_daemon.api.models.common import Response
from aacmm_daemon.emulator import ArmConfigError, EmulatorProcessError, MotionError
from aacmm_daemon.kinematics import CalibrationError, ParameterSetError
from aacmm_daemon.kinematics.inverse import InverseKinematicsError
from aacmm_daemon.services import (
    ActivationRefusedError,
    InvalidInputError,
    NoLivePointError,
    NotFoundError,
)
from aacmm_daemon.store import (
    ConflictError,
    InvalidRecordError,
    MissingRecordError,
    StoreClosedError,
    StoreError,
    StoreFullError,
)
from aacmm_daemon.verification import VerificationError

log = logging.getLogger(__name__)

MEDIA_TYPE = "application/problem+json"
TYPE_PREFIX = "urn:aacmm-daemon:problem:"


class FieldError(Response):
    field: str = Field(description="dotted location, e.g. 'body.q_deg.2'")
    message: str
    type: str = Field(description="pydantic error type, e.g. 'finite_number'")


class Problem(Response):
    """RFC 9457 problem details."""

    type: str = Field(description="URI naming the kind of problem ('about:blank': plain HTTP)")
    title: str
    status: int
    detail: str
    instance: str | None = Field(default=None, description="the request path")
    errors: list[FieldError] | None = Field(default=None, description="validation errors")


def problem_body(
    status: int,
    detail: str,
    *,
    kind: str | None = None,
    instance: str | None = None,
    **extra: Any,
) -> dict[str, Any]:
    body: dict[str, Any] = {
        "type": TYPE_PREFIX + kind if kind else "about:blank",
        "title": HTTPStatus(status).phrase,
        "status": status,
        "detail": detail,
    }
    if instance is not None:
        body["instance"] = instance
    body.update(extra)
    return body


def problem_response(
    status: int,
    detail: str,
    *,
    kind: str | None = None,
    instance: str | None = None,
    headers: dict[str, str] | None = None,
    **extra: Any,
) -> JSONResponse:
    return JSONResponse(
        problem_body(status, detail, kind=kind, instance=instance, **extra),
        status_code=status,
        media_type=MEDIA_TYPE,
        headers=headers,
    )


async def send_problem(
    send: Send,
    status: int,
    detail: str,
    *,
    kind: str,
    headers: dict[str, str] | None = None,
    instance: str | None = None,
    **extra: Any,
) -> None:
    """A problem from plain ASGI middleware (before any route runs)."""
    problem = problem_body(status, detail, kind=kind, instance=instance, **extra)
    body = json.dumps(problem, separators=(",", ":")).encode()
    raw = [(b"content-type", MEDIA_TYPE.encode()), (b"content-length", str(len(body)).encode())]
    raw += [(k.lower().encode(), v.encode()) for k, v in (headers or {}).items()]
    await send({"type": "http.response.start", "status": status, "headers": raw})
    await send({"type": "http.response.body", "body": body})


_MAPPED: tuple[tuple[type[Exception], int, str], ...] = (
    (NotFoundError, 404, "not-found"),
    (MissingRecordError, 404, "not-found"),
    (ActivationRefusedError, 409, "activation-refused"),
    (ConflictError, 409, "conflict"),
    (NoLivePointError, 503, "no-live-point"),
    (StoreClosedError, 503, "shutting-down"),
    (EmulatorProcessError, 503, "emulator-unavailable"),
    (StoreFullError, 507, "insufficient-storage"),
    (CalibrationError, 422, "calibration-input"),
    (VerificationError, 422, "verification-input"),
    (InverseKinematicsError, 422, "unreachable"),
    (InvalidInputError, 422, "invalid-input"),
    (InvalidRecordError, 422, "invalid-input"),
    (ParameterSetError, 422, "invalid-parameter-set"),
    (MotionError, 422, "invalid-pose"),
    (ArmConfigError, 422, "invalid-emulator-setting"),
)


def _field(location: tuple[Any, ...] | list[Any]) -> str:
    return ".".join(str(part) for part in location)


def _validation_errors(
    exc: RequestValidationError | WebSocketRequestValidationError,
) -> list[dict[str, str]]:
    return [
        {"field": _field(error.get("loc", ())), "message": error["msg"], "type": error["type"]}
        for error in exc.errors()
    ]


def _validation_detail(errors: list[dict[str, str]]) -> str:
    return "the request is not valid: " + "; ".join(
        f"{e['field']}: {e['message']}" for e in errors[:5]
    )


def _allowed_methods(request: Request) -> list[str]:
    """Every method of every route at this path (Starlette names only the first route's)."""
    methods: set[str] = set()
    probe = {"type": "http", "path": request.scope["path"], "root_path": "", "method": "-"}
    routes = list(request.app.router.routes)
    while routes:
        route = routes.pop()
        included = getattr(route, "original_router", None)  # FastAPI's include_router wrapper
        if included is not None:
            routes.extend(included.routes)
        elif route.matches(probe)[0] is not Match.NONE:
            methods.update(getattr(route, "methods", None) or ())
    return sorted(methods)


WS_POLICY_VIOLATION = 1008
CLOSE_REASON_BYTES = 123


def install(app: FastAPI) -> None:
    """Register the handlers on the app (no global state: each app gets its own)."""

    async def validation(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = _validation_errors(exc)
        return problem_response(
            422,
            _validation_detail(errors),
            kind="validation",
            instance=request.url.path,
            errors=errors,
        )

    async def websocket_validation(
        websocket: WebSocket, exc: WebSocketRequestValidationError
    ) -> None:
        """A bad query on a WebSocket (rate_hz=-1) is refused at the handshake with the same
        422 problem as over HTTP, not the bare 403 a close before accepting would give."""
        errors = _validation_errors(exc)
        detail = _validation_detail(errors)
        if "websocket.http.response" in websocket.scope.get("extensions", {}):
            path = websocket.url.path
            response = problem_response(
                422, detail, kind="validation", instance=path, errors=errors
            )
            await websocket.send_denial_response(response)
        else:
            reason = detail.encode()[:CLOSE_REASON_BYTES].decode(errors="ignore")
            await websocket.close(code=WS_POLICY_VIOLATION, reason=reason)

    async def http_error(request: Request, exc: StarletteHTTPException) -> JSONResponse:
        detail = exc.detail if isinstance(exc.detail, str) else HTTPStatus(exc.status_code).phrase
        headers = exc.headers
        if exc.status_code == 404 and exc.detail == "Not Found":
            detail = f"there is no resource at {request.url.path}"
        if exc.status_code == 405:
            allowed = _allowed_methods(request)
            headers = {**(headers or {}), "Allow": ", ".join(allowed)}
            detail = (
                f"{request.method} is not allowed on {request.url.path}: use {', '.join(allowed)}"
            )
        return problem_response(exc.status_code, detail, instance=request.url.path, headers=headers)

    async def domain(request: Request, exc: Exception) -> JSONResponse:
        for kind_of, status, kind in _MAPPED:
            if isinstance(exc, kind_of):
                extra: dict[str, Any] = {}
                if isinstance(exc, ActivationRefusedError):
                    extra = {
                        "candidate_rms_mm": exc.candidate_rms_mm,
                        "active_rms_mm": exc.active_rms_mm,
                    }
                return problem_response(
                    status, str(exc), kind=kind, instance=request.url.path, **extra
                )
        raise exc

    async def store_failure(request: Request, exc: StoreError) -> JSONResponse:
        log.error("store failure on %s %s: %s", request.method, request.url.path, exc)
        return problem_response(500, str(exc), kind="store", instance=request.url.path)

    app.add_exception_handler(RequestValidationError, validation)
    app.add_exception_handler(WebSocketRequestValidationError, websocket_validation)
    app.add_exception_handler(StarletteHTTPException, http_error)
    for kind_of, _, _ in _MAPPED:
        app.add_exception_handler(kind_of, domain)
    app.add_exception_handler(StoreError, store_failure)


class CrashGuard:
    """Around the body check and the routes: an unexpected exception there is logged once and
    becomes a 500 problem+json, the one error format clients parse (not a plain-text 500)."""

    def __init__(self, app: ASGIApp) -> None:
        self.app = app

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        started = False

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, receive, tracking_send)
        except Exception:
            log.exception("unexpected error on %s %s", scope.get("method"), scope.get("path"))
            if started:
                raise
            await send_problem(
                send,
                500,
                "the daemon hit an unexpected error; it has been logged. Please report it.",
                kind="internal",
            )
