"""The probe library: list, add or update, activate, and calibrate a probe's offset."""

from __future__ import annotations

from functools import partial
from typing import Annotated

import anyio.to_thread
from fastapi import APIRouter, Path, Query, Request, Response

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.probes import (
    ProbeActivated,
    ProbeCalibrationRequest,
    ProbeCalibrationResult,
    ProbeCreate,
    ProbeList,
    ProbeName,
    ProbeSaved,
    calibration_payload,
)
from aacmm_daemon.api.pagination import NamePageQuery
from aacmm_daemon.api.problems import Problem

router = APIRouter(prefix="/v1/probes", tags=["probes"])

NOT_FOUND = {404: {"model": Problem, "description": "no probe of that name (or no session)"}}
CONFLICT = {
    409: {
        "model": Problem,
        "description": "another parameter set was activated at the same moment: try again",
    }
}
Name = Annotated[ProbeName, Path(description="the probe's name")]


@router.get("", response_model=ProbeList)
def list_probes(context: Context, request: Request, page: NamePageQuery) -> object:
    """The probes of the library by name, a page at a time, and which one is active."""
    rows = context.store.probes(str(page.after), page.fetch)
    probes, following = page.cut(request, rows, lambda p: p.name)
    active = context.probes.active()
    return {
        "active": None if active is None else active.name,
        "probes": [p.to_dict() for p in probes],
        "next": following,
    }


@router.post(
    "",
    status_code=201,
    response_model=ProbeSaved,
    responses={200: {"description": "an existing probe was updated"}, **CONFLICT},
)
def save_probe(body: ProbeCreate, context: Context, response: Response) -> object:
    """Add a probe, or update the probe of that name (201 when added, 200 when updated).

    Updating the ACTIVE probe re-activates it, so live points use the new offset at once."""
    probe, created, record = context.probes.add(
        body.name, body.offset_mm, body.ball_diameter_mm, body.axis
    )
    if not created:
        response.status_code = 200
    return {
        "probe": probe.to_dict(),
        "created": created,
        "parameter_set": None if record is None else record.to_dict(),
    }


@router.post("/{name}/activate", response_model=ProbeActivated, responses={**NOT_FOUND, **CONFLICT})
def activate_probe(name: Name, context: Context) -> object:
    """Make this the probe in use: a new version of the active parameter set, with probe_mm
    replaced by the probe's offset, is stored and activated atomically for live points."""
    activation = context.probes.activate(name)
    record = activation.parameter_set
    return {"probe": activation.probe.to_dict(), "parameter_set": record.to_dict()}


@router.post(
    "/{name}/calibrate",
    response_model=ProbeCalibrationResult,
    responses={
        **NOT_FOUND,
        **CONFLICT,
        422: {
            "model": Problem,
            "description": "not a cone session, too few or too similar articulations",
        },
    },
)
async def calibrate_probe(
    name: Name,
    body: ProbeCalibrationRequest,
    request: Request,
    context: Context,
    activate: Annotated[
        bool, Query(description="also activate the probe with its new offset")
    ] = False,
) -> object:
    """Identify the probe's offset (probe_x, probe_y, probe_z) from one cone session, holding
    the active set's arm geometry: the quick routine after a probe change. The new offset is
    stored on the probe; live points use it once the probe is (or already was) active."""
    run = partial(context.probes.calibrate, name, body.session_id, activate=activate)
    calibration = await anyio.to_thread.run_sync(run, limiter=request.app.state.calibration_limiter)
    return calibration_payload(calibration)
