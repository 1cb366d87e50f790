"""Capture sessions and their points: create, capture, annotate, delete, export, recompute.

Routes are plain functions: FastAPI runs them in its thread pool, where the store's blocking
calls belong. Each write returns only after the store has committed it.
"""

from __future__ import annotations

import functools
from collections.abc import Iterator, Sequence
from enum import StrEnum
from typing import Annotated

from fastapi import APIRouter, Body, Query, Request
from fastapi.responses import Response

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.export_streams import Renderer, export_response, session_points
from aacmm_daemon.api.models.points import CapturedPoint, CaptureRequest, NoteUpdate, PointList
from aacmm_daemon.api.models.sessions import SessionCreate, SessionList, SessionModel
from aacmm_daemon.api.pagination import MAX_ID, PageQuery, PathId, PointPageQuery
from aacmm_daemon.api.problems import Problem
from aacmm_daemon.driver import LinkState
from aacmm_daemon.services import NotFoundError
from aacmm_daemon.services.artefacts import complete_artefact
from aacmm_daemon.services.exports import (
    Chunks,
    joints_csv,
    measured_csv,
    observations_csv,
    points_asc,
    points_ply,
    recompute,
    with_directions,
)
from aacmm_daemon.store import Session, StoredPoint

router = APIRouter(prefix="/v1/sessions", tags=["sessions"])

NOT_FOUND = {404: {"model": Problem, "description": "no such session or point"}}


class ExportFormat(StrEnum):
    json = "json"
    csv = "csv"
    observations = "observations"
    joints = "joints"
    asc = "asc"
    ply = "ply"


EXPORT_FILES = {
    ExportFormat.csv: ("text/csv", "csv"),
    ExportFormat.observations: ("text/csv", "observations.csv"),
    ExportFormat.joints: ("text/csv", "joints.csv"),
    ExportFormat.asc: ("text/plain", "asc"),
    ExportFormat.ply: ("application/x-ply", "ply"),
}


def _session(context: Context, session_id: int) -> Session:
    session = context.store.session(session_id)
    if session is None:
        raise NotFoundError(f"session {session_id} does not exist")
    return session


@router.post(
    "",
    status_code=201,
    response_model=SessionModel,
    responses={422: {"model": Problem, "description": "an artefact that does not fit the kind"}},
)
def create_session(body: SessionCreate, context: Context) -> dict[str, object]:
    """Open a new session; probe triggers go to the newest session that is still open.

    The kind says what the points are for and which artefact they touch (see `kind`); the
    artefact is checked against the kind and stored with its defaults filled in."""
    artefact = complete_artefact(body.kind, body.artefact, context.probes.active())
    return context.store.create_session(body.name, body.kind, artefact).to_dict()


@router.get("", response_model=SessionList)
def list_sessions(context: Context, request: Request, page: PageQuery) -> dict[str, object]:
    """The sessions, oldest first, a page at a time, with kind, artefact and point count."""
    rows = context.store.sessions(int(page.after), page.fetch)
    sessions, following = page.cut(request, rows, lambda s: s.id)
    return {"sessions": [s.to_dict() for s in sessions], "next": following}


@router.get("/{session_id}", response_model=SessionModel, responses=NOT_FOUND)
def get_session(session_id: PathId, context: Context) -> dict[str, object]:
    """One session: kind, artefact (mm), whether it is open, how many points it holds."""
    return _session(context, session_id).to_dict()


@router.post("/{session_id}/close", response_model=SessionModel, responses=NOT_FOUND)
def close_session(session_id: PathId, context: Context) -> dict[str, object]:
    """Close a session: it takes no more points (closing twice is harmless)."""
    session = context.store.close_session(session_id)
    if session is None:
        raise NotFoundError(f"session {session_id} does not exist")
    return session.to_dict()


@router.post(
    "/{session_id}/points",
    status_code=201,
    response_model=CapturedPoint,
    responses={
        **NOT_FOUND,
        409: {"model": Problem, "description": "the session is closed"},
        503: {
            "model": Problem,
            "description": "the arm is not streaming, or no frame came within 0.5 s",
        },
    },
)
def capture_point(
    session_id: PathId, context: Context, body: Annotated[CaptureRequest | None, Body()] = None
) -> dict[str, object]:
    """Capture the arm's current pose now, with an optional reference from an instrument:
    the pose of the first frame received after the request (503 when none comes within
    0.5 s, or the arm is not streaming). The body may be left out (no reference, no note)."""
    body = body or CaptureRequest()
    stored = context.capture.capture_now(
        session_id,
        context.pipeline.next_point,
        context.link.state is LinkState.STREAMING,
        reference_mm=body.reference_mm,
        note=body.note,
    )
    return stored.to_dict()


@router.get(
    "/{session_id}/points",
    response_model=PointList,
    responses={
        **NOT_FOUND,
        200: {
            "description": "JSON {'points': [...]}; format=csv: the measured points "
            "(x_mm,y_mm,z_mm,i,j,k,q1_deg..q6_deg); format=observations: the observations CSV "
            "(q1_deg..q6_deg,x_mm,y_mm,z_mm with the REFERENCE coordinates; points without "
            "a reference are left out); format=joints: q1_deg..q6_deg of every point (what "
            "`aacmm-daemon verify` reads); format=asc: 'X Y Z I J K' lines; format=ply: an "
            "ASCII PLY of the measured points with the probe direction as normal",
            "content": {"text/csv": {}, "text/plain": {}, "application/x-ply": {}},
        },
    },
)
def list_points(
    session_id: PathId,
    context: Context,
    request: Request,
    page: PointPageQuery,
    export: Annotated[
        ExportFormat,
        Query(alias="format", description="json, csv, observations, joints, asc or ply"),
    ] = ExportFormat.json,
    parameters: Annotated[
        int | None,
        Query(
            ge=1, le=MAX_ID, description="recompute x, y, z with this stored parameter set (q_deg)"
        ),
    ] = None,
) -> object:
    """The session's points in capture order (mm and degrees): as JSON a page at a time
    (`limit`, `after`, `next`); as a file (csv, observations, joints, asc, ply) the whole
    session, streamed.
    With `parameters`, as that parameter set would have measured them."""
    transform = None
    if parameters is not None:
        geometry = context.parameters.parameter_set(parameters)
        transform = functools.partial(recompute, parameter_set_id=parameters, parameters=geometry)
    if export is ExportFormat.json:
        rows = context.store.points(session_id, int(page.after), page.fetch)
        if rows is None:
            raise NotFoundError(f"session {session_id} does not exist")
        points, following = page.cut(request, rows, lambda p: p.id)
        if transform is not None:
            points = list(transform(points))
        return {"points": [p.to_dict() for p in points], "next": following}
    directions = functools.partial(with_directions, parameters=context.parameters.parameter_set)

    def prepared(page: Sequence[StoredPoint]) -> list[StoredPoint]:
        return directions(page if transform is None else transform(page))

    stream = session_points(context.store, session_id, prepared)
    media_type, extension = EXPORT_FILES[export]
    render: Renderer = {
        ExportFormat.csv: measured_csv,
        ExportFormat.observations: observations_csv,
        ExportFormat.joints: joints_csv,
        ExportFormat.asc: points_asc,
        ExportFormat.ply: functools.partial(_ply, session_id=session_id),
    }[export]
    return export_response(render, stream, media_type, f"session-{session_id}.{extension}")


def _ply(points: Iterator[StoredPoint], session_id: int) -> Chunks:
    kept = list(points)  # the PLY header states the vertex count
    ids = {p.parameter_set_id for p in kept}
    return points_ply(kept, f"aacmm-daemon session {session_id}, mm, parameter sets {sorted(ids)}")


@router.get("/{session_id}/points/{point_id}", response_model=CapturedPoint, responses=NOT_FOUND)
def get_point(session_id: PathId, point_id: PathId, context: Context) -> dict[str, object]:
    """One stored point: position (mm), joint angles (degrees), raw counts, times, reference."""
    point = context.store.point(session_id, point_id)
    if point is None:
        raise NotFoundError(f"session {session_id} has no point {point_id}")
    return point.to_dict()


@router.patch("/{session_id}/points/{point_id}", response_model=CapturedPoint, responses=NOT_FOUND)
def annotate_point(
    session_id: PathId, point_id: PathId, body: NoteUpdate, context: Context
) -> dict[str, object]:
    """Set or clear the point's note (e.g. 'mis-trigger', 'cone A, articulation 3')."""
    point = context.store.annotate_point(session_id, point_id, body.note)
    if point is None:
        raise NotFoundError(f"session {session_id} has no point {point_id}")
    return point.to_dict()


@router.delete("/{session_id}/points/{point_id}", status_code=204, responses=NOT_FOUND)
def delete_point(session_id: PathId, point_id: PathId, context: Context) -> Response:
    """Delete a point (a mis-trigger); its id is never reused."""
    if not context.store.delete_point(session_id, point_id):
        raise NotFoundError(f"session {session_id} has no point {point_id}")
    return Response(status_code=204)
