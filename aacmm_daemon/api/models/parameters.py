"""Parameter sets (the DH geometry of the arm) and their version history."""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field

from aacmm_daemon.api.models.common import (
    AngleIn,
    FiniteFloat,
    LengthIn,
    Paged,
    RequestBody,
    Response,
    Vector3,
    Vector3In,
)

JOINTS = "joint 1 first; T = Rz(q + theta) Tz(d) Tx(a) Rx(alpha) (standard DH)"
PROBE = "probe tip in frame 6, mm (the paper's l is z)"


class Joint(Response):
    """One joint's standard DH parameters, as stored."""

    a_mm: FiniteFloat = Field(description="link length a_i in mm")
    d_mm: FiniteFloat = Field(description="link offset d_i in mm")
    theta_deg: FiniteFloat = Field(description="joint angle offset theta_i in degrees")
    alpha_deg: FiniteFloat = Field(description="link twist alpha_i in degrees")


class ParameterSetDocument(Response):
    """The parameter-set JSON of docs/interfaces.md; extra keys (name, notes, ...) are kept."""

    model_config = ConfigDict(allow_inf_nan=False, extra="allow")

    model: Literal["dh"] = Field(default="dh", description="only standard DH is supported")
    joints: list[Joint] = Field(min_length=6, max_length=6, description=JOINTS)
    probe_mm: Vector3 = Field(description=PROBE)


class JointIn(RequestBody):
    """One joint of an uploaded set: lengths within ±1e6 mm, angles within ±3600°."""

    a_mm: LengthIn
    d_mm: LengthIn
    theta_deg: AngleIn
    alpha_deg: AngleIn


class ParameterSetUpload(RequestBody):
    """A parameter-set JSON document to store; extra keys (name, notes, ...) are kept."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="allow")

    model: Literal["dh"] = Field(default="dh", description="only standard DH is supported")
    joints: list[JointIn] = Field(min_length=6, max_length=6, description=JOINTS)
    probe_mm: Vector3In = Field(description=PROBE)
    notes: str | None = Field(default=None, max_length=4000, description="why this set exists")


class ParameterRecordModel(Response):
    id: int = Field(description="parameter set id (a version; never reused)")
    parameters: ParameterSetDocument
    source: str = Field(description="nominal, upload, calibration or probe")
    notes: str
    created: float = Field(description="unix seconds")
    calibration_id: int | None = Field(description="the calibration that produced the set")
    active: bool


class ParameterHistory(Paged):
    active_id: int = Field(description="id of the set compensating live points now")
    parameter_sets: list[ParameterRecordModel] = Field(description="oldest first")


class ActiveParameters(Response):
    id: int = Field(description="id of the set compensating live points now")
    parameters: ParameterSetDocument
