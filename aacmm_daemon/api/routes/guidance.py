"""Pose guidance: the poses a session should capture next for the best calibration."""

from __future__ import annotations

from functools import partial
from typing import Annotated, Any

import anyio.to_thread
from fastapi import APIRouter, Path, Query, Request
from pydantic import ConfigDict, Field

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.common import Response
from aacmm_daemon.api.problems import Problem
from aacmm_daemon.kinematics.guidance import MAX_SUGGESTIONS

router = APIRouter(prefix="/v1/sessions", tags=["calibration"])


class Suggestion(Response):
    q_deg: list[float] = Field(description="the pose to capture, joints 1..6, degrees")
    predicted_error_mm: dict[str, float] = Field(
        description="rms and max predicted workspace error once this pose (and the ones "
        "before it in the list) is added, mm"
    )


class GuidanceModel(Response):
    """Suggested next poses, best first, from an I-optimal (integrated-variance) greedy design."""

    model_config = ConfigDict(extra="allow")

    session_id: int
    parameter_set_id: int = Field(description="the active set the guidance was computed for")
    poses: int = Field(description="poses the session has so far")
    predicted_error_mm: dict[str, float] | None = Field(
        description="rms and max predicted workspace error with the poses so far (null while "
        "they are fewer than the identifiable parameters need)"
    )
    suggestions: list[Suggestion]
    joint_coverage: list[dict[str, Any]] = Field(
        description="per joint: the captured range and its fraction of the joint's range"
    )


@router.get(
    "/{session_id}/guidance",
    response_model=GuidanceModel,
    responses={
        404: {"model": Problem, "description": "no such session"},
        422: {
            "model": Problem,
            "description": "the active geometry has no reachable workspace to guide over",
        },
    },
)
async def guidance(
    session_id: Annotated[int, Path(ge=1, le=2**63 - 1)],
    request: Request,
    context: Context,
    count: Annotated[int, Query(ge=1, le=MAX_SUGGESTIONS, description="poses to suggest")] = 10,
    uncertainty_mm: Annotated[
        float, Query(gt=0.0, le=100.0, description="reference instrument uncertainty, mm")
    ] = 0.005,
) -> object:
    """The poses to capture next so the calibration's predicted workspace error drops most.

    Greedy I-optimal selection over a seeded set of reachable candidate poses within the joint
    ranges, given the session's poses so far (any kind: their joint angles count). Each
    suggestion carries the predicted workspace error once it is captured."""
    run = partial(
        context.calibrations.guide, session_id, count=count, uncertainty_mm=uncertainty_mm
    )
    return await anyio.to_thread.run_sync(run, limiter=request.app.state.calibration_limiter)
