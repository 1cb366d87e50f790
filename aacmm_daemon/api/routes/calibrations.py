"""Calibration runs and the guarded activation of their results."""

from __future__ import annotations

from functools import partial
from typing import Annotated, Any

import anyio.to_thread
import orjson
import pydantic_core
from fastapi import APIRouter, Query, Request, Response

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.calibrations import (
    CalibrationList,
    CalibrationReport,
    CalibrationRequest,
    report_payload,
)
from aacmm_daemon.api.models.parameters import ParameterRecordModel
from aacmm_daemon.api.pagination import PageQuery, PathId
from aacmm_daemon.api.problems import Problem
from aacmm_daemon.kinematics.point_residuals import PointResiduals
from aacmm_daemon.services.calibration import cycles_deferred
from aacmm_daemon.store import CalibrationRecord

router = APIRouter(prefix="/v1/calibrations", tags=["calibration"])

NOT_FOUND = {404: {"model": Problem, "description": "no such calibration or session"}}


def _points_json(points: Any) -> bytes:
    """The points as JSON: orjson (a third of pydantic's time on 2,000 points) where it wrote
    no `null`, so had neither a None nor a NaN or Infinity (which it would write as null
    silently); anything else, and whatever it refuses, as pydantic writes it. Points held as
    columns (PointResiduals) are made into their dicts first: orjson writes those faster
    than anything that could write the columns to the same text in Python."""
    if isinstance(points, PointResiduals):
        points = list(points)
    try:
        written = orjson.dumps(points)
    except TypeError:
        return pydantic_core.to_json(points)
    return pydantic_core.to_json(points) if b"null" in written else written


def _with_points(body: dict[str, Any], points: Any) -> bytes:
    """`body` as JSON with `points` as the value of its "points" key, in that key's place."""
    keys = list(body)
    at = keys.index("points")
    before = pydantic_core.to_json({k: body[k] for k in keys[:at]})[:-1]
    after = pydantic_core.to_json({k: body[k] for k in keys[at + 1 :]})[1:]
    return b"".join(
        (
            before,
            b"," if at else b"",
            b'"points":',
            _points_json(points),
            b"," if len(after) > 1 else b"",
            after,
        )
    )


def report_response(record: CalibrationRecord, status_code: int = 200) -> Response:
    """The report as CalibrationReport documents it, its `points` written as stored.

    Everything else goes through the model; the points (thousands of small objects, already
    checked and finite in the store) are not validated again one by one: through the
    response model they cost 30 ms of a 2,000-point calibration, written directly 0.6 ms.
    """
    payload = report_payload(record)
    points = payload.pop("points", [])
    body = CalibrationReport.model_validate(payload).model_dump(mode="json")
    return Response(_with_points(body, points), status_code, media_type="application/json")


@router.post(
    "",
    status_code=201,
    response_model=CalibrationReport,
    responses={
        **NOT_FOUND,
        422: {
            "model": Problem,
            "description": "unusable input: too few points, degenerate poses, a session "
            "without reference points, unknown parameter names, a length bar whose points do "
            "not form two ends, or observations that cannot fix the geometry (e.g. cones only: "
            "the overall scale is unobservable without a length bar)",
        },
    },
)
async def calibrate(body: CalibrationRequest, request: Request, context: Context) -> object:
    """Identify the geometry from sessions of any kinds, starting from the active set.

    Reference points alone are the paper's calibration. Artefact sessions (cones, length bars,
    spheres; see POST /v1/sessions) make an on-site calibration: the artefacts' positions are
    unknowns, a rigid motion of the whole arm is unobservable (theta1, d1 ... are fixed and
    reported), and at least one length bar is needed to fix the scale. `observations` says
    what each session contributed.

    Runs in a worker thread (one calibration at a time), its response body too, so live
    streaming carries on. The identified set is stored as a new, inactive parameter set
    (`parameter_set_id`).
    """
    run = partial(
        context.calibrations.run,
        body.fit_ids(),
        body.validation_ids(),
        body.free,
        robust=body.robust,
        reference_uncertainty_mm=body.reference_uncertainty_mm,
        operator=body.operator,
        model=body.model,
        temperatures_c=body.temperatures_c,
        joint_resolution_deg=body.joint_resolution_deg,
    )
    limiter = request.app.state.calibration_limiter

    def respond() -> Response:
        with cycles_deferred():  # until the report is written and freed (see its docstring)
            return report_response(run(), 201)

    return await anyio.to_thread.run_sync(respond, limiter=limiter)


@router.get("", response_model=CalibrationList)
def list_calibrations(context: Context, request: Request, page: PageQuery) -> object:
    """The stored calibration reports, oldest first, a page at a time."""
    rows = context.store.calibrations(int(page.after), page.fetch)
    reports, following = page.cut(request, rows, lambda r: r.id)
    return {"calibrations": [report_payload(r) for r in reports], "next": following}


@router.get("/{calibration_id}", response_model=CalibrationReport, responses=NOT_FOUND)
def get_calibration(calibration_id: PathId, context: Context) -> object:
    """One calibration report: identified parameters, residuals before and after (mm)."""
    with cycles_deferred():  # thousands of per-point dicts, freed once written
        return report_response(context.calibrations.record(calibration_id))


@router.post(
    "/{calibration_id}/activate",
    response_model=ParameterRecordModel,
    responses={
        **NOT_FOUND,
        409: {
            "model": Problem,
            "description": "the calibrated set's rms distance error on the validation session "
            "(or, without one, on the calibration session) is larger than the active set's "
            "on the same points; the problem carries candidate_rms_mm and active_rms_mm",
        },
    },
)
def activate_calibration(
    calibration_id: PathId,
    context: Context,
    force: Annotated[
        bool, Query(description="activate even when it fits the validation data worse")
    ] = False,
) -> object:
    """Make the calibration's parameter set the active one (atomic for live points)."""
    return context.calibrations.activate(calibration_id, force=force).to_dict()
