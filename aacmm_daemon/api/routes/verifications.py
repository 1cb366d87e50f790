"""Verification tests on sessions (SPAT, sphere, L_Dia, E_Uni, volumetric), stored."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query, Request

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.verifications import (
    VerificationList,
    VerificationModel,
    VerificationRequest,
    verification_payload,
)
from aacmm_daemon.api.pagination import MAX_ID, PageQuery, PathId
from aacmm_daemon.api.problems import Problem

router = APIRouter(prefix="/v1/verifications", tags=["verification"])

NOT_FOUND = {404: {"model": Problem, "description": "no such verification, session or set"}}


@router.post(
    "",
    status_code=201,
    response_model=VerificationModel,
    responses={
        **NOT_FOUND,
        422: {
            "model": Problem,
            "description": "a session of the wrong kind, too few points, points that do not "
            "describe the artefact (e.g. a length bar with unequal touches per end)",
        },
    },
)
def verify(body: VerificationRequest, context: Context) -> object:
    """Run a verification test on sessions and store the result with its sessions and its
    parameter set. The points are recomputed from their joint angles with `parameter_set_id`
    (default: the active set), so the same session can be verified before and after a
    calibration."""
    record = context.verifications.run(
        body.kind,
        body.sessions(),
        body.parameter_set_id,
        mpe_mm=body.mpe_mm,
        procedure=body.procedure,
        hold_radius=body.hold_radius,
    )
    return verification_payload(record)


@router.get("", response_model=VerificationList, responses=NOT_FOUND)
def list_verifications(
    context: Context,
    request: Request,
    page: PageQuery,
    session_id: Annotated[
        int | None,
        Query(ge=1, le=MAX_ID, description="only the verifications that used this session"),
    ] = None,
) -> object:
    """The stored verifications (figures in mm), oldest first, or those of one session, a page
    at a time."""
    records = context.verifications.records(session_id, int(page.after), page.fetch)
    shown, following = page.cut(request, records, lambda r: r.id)
    return {"verifications": [verification_payload(r) for r in shown], "next": following}


@router.get("/{verification_id}", response_model=VerificationModel, responses=NOT_FOUND)
def get_verification(verification_id: PathId, context: Context) -> object:
    """One stored verification: its test, sessions, parameter set and figures (mm)."""
    return verification_payload(context.verifications.record(verification_id))
