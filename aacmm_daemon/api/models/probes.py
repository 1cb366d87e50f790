"""The probe library: named probes, the active one, and probe-offset calibration."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import ConfigDict, Field

from aacmm_daemon.api.models.common import (
    DiameterIn,
    Id,
    Paged,
    RequestBody,
    Response,
    Vector3,
    Vector3In,
)
from aacmm_daemon.api.models.parameters import ParameterRecordModel
from aacmm_daemon.services.probes import ProbeCalibrationOutcome

ProbeName = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9._-]*$",
        description="probe name: letters, digits and . _ -",
    ),
]


class ProbeCreate(RequestBody):
    """A probe to add, or new figures for the probe of that name."""

    name: ProbeName
    offset_mm: Vector3In = Field(
        description="ball centre in the frame of joint 6, [x, y, z] mm (probe_x, probe_y, "
        "probe_z of the parameter set)"
    )
    ball_diameter_mm: DiameterIn = Field(description="probe ball diameter, mm (0: a point probe)")
    axis: Vector3In | None = Field(
        default=None,
        description="stylus direction (dimensionless) in the frame of joint 6, from the arm "
        "towards the tip (normalised; default [0, 0, 1], frame 6's z axis). Points report "
        "ijk = the opposite direction in the base frame",
    )


class ProbeModel(Response):
    id: int
    name: str
    offset_mm: Vector3 = Field(description="ball centre in frame 6, mm")
    ball_diameter_mm: float = Field(description="mm")
    axis: Vector3 = Field(
        description="stylus direction in frame 6, arm towards tip (unit vector, dimensionless)"
    )
    created: float = Field(description="unix seconds")
    updated: float = Field(description="unix seconds")
    active: bool = Field(description="whether live points are computed with this probe")


class ProbeList(Paged):
    active: str | None = Field(description="the active probe's name (null: none selected)")
    probes: list[ProbeModel] = Field(description="by name")


class ProbeSaved(Response):
    probe: ProbeModel
    created: bool = Field(description="false when an existing probe was updated")
    parameter_set: ParameterRecordModel | None = Field(
        description="the new active parameter set, when the active probe was updated"
    )


class ProbeActivated(Response):
    probe: ProbeModel
    parameter_set: ParameterRecordModel = Field(
        description="the active parameter set now: the previous active set with probe_mm "
        "replaced by the probe's offset (the previous set itself when they already agreed)"
    )


class ProbeCalibrationRequest(RequestBody):
    session_id: Id = Field(
        description="a cone (or spat) session: one seat touched in many articulations with "
        "this probe"
    )


class ProbeCalibrationReport(Response):
    """The probe-offset identification (kinematics.identify_probe): only probe_x, probe_y and
    probe_z change, the cone's position is a nuisance unknown. More keys may appear."""

    model_config = ConfigDict(allow_inf_nan=False, extra="allow")

    probe_mm: Vector3 = Field(description="the identified offset, mm")
    previous_probe_mm: Vector3 = Field(description="the offset it started from, mm")
    uncertainty_mm: Vector3 | None = Field(description="standard uncertainty per axis, mm")
    seat_mm: Vector3 = Field(description="the fitted cone position, base frame, mm")
    articulations: int
    residual_sigma_mm: float | None = Field(description="residual standard deviation, mm")
    spat: dict[str, Any] = Field(
        description="SPAT figures of the cone (max_radial_mm, two_sigma_radial_mm, "
        "half_range_mm) with the previous offset ('before') and the identified one ('after')"
    )


class ProbeCalibrationResult(Response):
    probe: ProbeModel = Field(description="the probe with its new, identified offset")
    session_id: int
    starting_parameter_set_id: int = Field(
        description="the active set whose arm geometry was held while identifying the offset"
    )
    previous_offset_mm: Vector3 = Field(description="the probe's offset before, mm")
    offset_change_mm: Vector3 = Field(description="new minus previous offset, mm")
    report: ProbeCalibrationReport
    parameter_set: ParameterRecordModel | None = Field(
        description="the new active parameter set, when the probe was activated (with "
        "activate=true, or because it already was the active probe)"
    )


def calibration_payload(calibration: ProbeCalibrationOutcome) -> dict[str, Any]:
    new, old = calibration.probe.offset_mm, calibration.previous_offset_mm
    return {
        "probe": calibration.probe.to_dict(),
        "session_id": calibration.session_id,
        "starting_parameter_set_id": calibration.starting_parameter_set_id,
        "previous_offset_mm": list(old),
        "offset_change_mm": [a - b for a, b in zip(new, old, strict=True)],
        "report": calibration.report,
        "parameter_set": None
        if calibration.parameter_set is None
        else calibration.parameter_set.to_dict(),
    }
