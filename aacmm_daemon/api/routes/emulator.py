"""Emulator mode only: move the emulated arm, fire its probe, read the reference truth, and
plan the poses of an on-site procedure (cone, length bar, sphere) on the arm's true geometry.

Outside emulator mode every route here answers 404 with a problem saying so, and the routes
are left out of the OpenAPI schema.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends

from aacmm_daemon.api.dependencies import Context
from aacmm_daemon.api.models.points import (
    EmulatorPose,
    EmulatorPoseState,
    EmulatorTrigger,
    EmulatorTruth,
)
from aacmm_daemon.api.models.scenarios import (
    ConeScenario,
    LengthBarScenario,
    ScenarioPlan,
    ScenarioRequest,
)
from aacmm_daemon.api.problems import Problem
from aacmm_daemon.emulator.process import ArmProcess
from aacmm_daemon.services import NotFoundError
from aacmm_daemon.services.scenarios import cone_plan, length_bar_plan, sphere_plan


async def emulated_arm(context: Context) -> ArmProcess:
    if context.emulator is None:
        raise NotFoundError(
            "the emulator routes exist only when the daemon runs with 'serve --emulator'"
        )
    return context.emulator


Arm = Annotated[ArmProcess, Depends(emulated_arm)]


def build_router(include_in_schema: bool) -> APIRouter:
    router = APIRouter(
        prefix="/v1/emulator",
        tags=["emulator"],
        include_in_schema=include_in_schema,
        responses={404: {"model": Problem, "description": "not in emulator mode"}},
    )

    @router.get("/pose", response_model=EmulatorPoseState)
    def get_pose(arm: Arm) -> object:
        """The pose the emulated arm holds now (degrees)."""
        return {"q_deg": arm.q_deg().tolist()}

    @router.post("/pose", response_model=EmulatorPoseState)
    def set_pose(body: EmulatorPose, arm: Arm) -> object:
        """Hold the emulated arm at this pose (degrees) from now on."""
        arm.set_pose(body.q_deg)
        return {"q_deg": list(body.q_deg)}

    @router.post("/trigger", response_model=EmulatorTrigger)
    def trigger(arm: Arm) -> object:
        """Press the emulated probe: the arm latches the pose and sends a PROBE_EVENT."""
        return {"event_id": arm.trigger()}

    @router.get("/truth", response_model=EmulatorTruth)
    def truth(arm: Arm) -> object:
        """Where the probe tip really is now, as a reference instrument would report it."""
        x, y, z = arm.true_point().tolist()
        return {"x_mm": x, "y_mm": y, "z_mm": z}

    @router.post(
        "/scenario",
        response_model=ScenarioPlan,
        responses={422: {"model": Problem, "description": "the artefact is out of reach"}},
    )
    def scenario(body: ScenarioRequest, arm: Arm) -> object:
        """The poses that seat the probe in a cone, touch a length bar's two seats or touch a
        sphere, solved by inverse kinematics on the emulated arm's TRUE geometry.

        The arm does not move: step through `poses` with POST /v1/emulator/pose and capture
        each into a session of `session_kind` with `artefact`. The same body (and seed) gives
        the same poses. `seating_noise_mm` scatters each seating by a few µm, as a hand does.
        """
        options = body.model_dump(exclude={"kind"})
        if isinstance(body, ConeScenario):
            plan = cone_plan(arm.truth, **options)
        elif isinstance(body, LengthBarScenario):
            plan = length_bar_plan(arm.truth, **options)
        else:
            plan = sphere_plan(arm.truth, **options)
        return plan.to_dict()

    return router
