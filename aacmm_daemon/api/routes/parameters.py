"""Parameter-set versions: history, upload, and (re)activation, which is also the rollback."""

from __future__ import annotations

from fastapi import APIRouter, Request

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.parameters import (
    ActiveParameters,
    ParameterHistory,
    ParameterRecordModel,
    ParameterSetUpload,
)
from aacmm_daemon.api.pagination import PageQuery, PathId
from aacmm_daemon.api.problems import Problem

router = APIRouter(prefix="/v1/parameters", tags=["parameters"])

NOT_FOUND = {404: {"model": Problem, "description": "no such parameter set"}}


@router.get("", response_model=ParameterHistory)
def history(context: Context, request: Request, page: PageQuery) -> object:
    """The stored sets, oldest first, a page at a time, and which one is active."""
    active_id, _ = context.parameters.active()
    rows = context.store.parameter_sets(int(page.after), page.fetch)
    records, following = page.cut(request, rows, lambda r: r.id)
    return {
        "active_id": active_id,
        "parameter_sets": [r.to_dict() for r in records],
        "next": following,
    }


@router.get("/active", response_model=ActiveParameters)
async def active(context: Context) -> object:
    """The set compensating live points now."""
    active_id, parameters = context.parameters.active()
    return {"id": active_id, "parameters": parameters.to_dict()}


@router.get("/{parameter_set_id}", response_model=ParameterRecordModel, responses=NOT_FOUND)
def get_parameter_set(parameter_set_id: PathId, context: Context) -> object:
    """One stored version: DH lengths in mm, angles in degrees, where it came from."""
    return context.parameters.record(parameter_set_id).to_dict()


@router.post(
    "",
    status_code=201,
    response_model=ParameterRecordModel,
    responses={422: {"model": Problem, "description": "not a usable parameter set"}},
)
def upload(body: ParameterSetUpload, context: Context) -> object:
    """Store a parameter-set JSON document (docs/interfaces.md) as a new, inactive version."""
    document = body.model_dump(mode="json", exclude_none=True)
    return context.parameters.upload(document, notes=body.notes or "").to_dict()


@router.post(
    "/{parameter_set_id}/activate", response_model=ParameterRecordModel, responses=NOT_FOUND
)
def activate(parameter_set_id: PathId, context: Context) -> object:
    """Make a stored set active: after a calibration, or to roll back to an earlier one."""
    return context.parameters.activate(parameter_set_id).to_dict()
