"""Verification requests and their stored results (ASME B89.4.22, ISO 10360-12), in mm."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, model_validator

from aacmm_daemon.api.models.common import ONE_OF_SESSION_FIELDS, Id, Paged, RequestBody, Response
from aacmm_daemon.services.verification import session_ids_of
from aacmm_daemon.store import VerificationRecord
from aacmm_daemon.verification.procedures import PLANS

ProcedureName = Literal[tuple(PLANS)]  # type: ignore[valid-type]
VerificationKind = Literal["spat", "sphere", "location", "length", "volumetric"]

KIND_DESCRIPTION = """\
- `spat`: ASME B89.4.22 single-point articulation test on one `cone`/`spat` session.
- `sphere`: ISO 10360-12 P_Size and P_Form (ASME effective diameter) on one `sphere` or
  `location` session of at least 25 points.
- `location`: ISO 10360-12 L_Dia on two or more `sphere`/`location` sessions of the same
  sphere, one per articulation (`session_ids`).
- `length`: ISO 10360-12 E_Uni on one or more `length_bar` sessions, one per placement; the
  k-th touch of each end makes the k-th length.
- `volumetric`: the ASME B89.4.22 volumetric test, computed as `length`.
"""


class VerificationRequest(RequestBody):
    model_config = ConfigDict(json_schema_extra=ONE_OF_SESSION_FIELDS)

    kind: VerificationKind = Field(description=KIND_DESCRIPTION)
    session_id: Id | None = Field(default=None, description="the session (single-session tests)")
    session_ids: Annotated[list[Id], Field(min_length=1, max_length=30)] | None = Field(
        default=None,
        description="several sessions (location: one per articulation; length "
        "and volumetric: one per placement); may be combined with session_id",
    )
    parameter_set_id: Id | None = Field(
        default=None,
        description="compute the points from their joint angles with this stored parameter "
        "set (default: the active one); verify a session with the set before and the set "
        "after a calibration to see what it changed",
    )
    mpe_mm: Annotated[float, Field(gt=0.0, le=1000.0)] | dict[str, float] | None = Field(
        default=None,
        description="the arm's maximum permissible error, mm: one number for the test's "
        "decision figures (spat two_delta_max_mm; sphere p_form_mm and |p_size_mm|; location "
        "l_dia_mm; length and volumetric max_abs_error_mm), or an object by figure; the "
        "result then carries pass, mpe_mm and checks",
    )
    procedure: ProcedureName | None = Field(
        default=None,
        description="a standard's test plan: the sessions are its positions (spat and sphere "
        "keep the worst); the result's procedure says what is complete and what is missing",
    )
    hold_radius: bool = Field(
        default=False,
        description="location only: hold every sphere fit at the artefact's center_radius_mm "
        "(steadier on 5 points) instead of fitting the radius as the standard does",
    )

    @model_validator(mode="after")
    def _some_session(self) -> VerificationRequest:
        if not self.sessions():
            raise ValueError("give the session to verify: session_id or session_ids")
        return self

    def sessions(self) -> list[int]:
        ids = ([] if self.session_id is None else [self.session_id]) + (self.session_ids or [])
        return list(dict.fromkeys(ids))


class Figures(Response):
    """The test's figures (mm) as `aacmm_daemon.verification` computes them; every test also
    names its `test` and `standard`. Main figures by test: spat — half_range_mm {x,y,z}
    ((max-min)/2 per axis), two_sigma_mm {x,y,z} (2 x sample std per axis), max_radial_mm
    (largest distance from the mean point), two_sigma_radial_mm (ASME 2s_SPAT); sphere —
    p_size_mm (fitted minus calibrated diameter), p_form_mm (radial range); articulated_location
    — l_dia_mm (diameter of the smallest sphere holding every articulation's centre); e_uni and
    volumetric — max_abs_error_mm, error_range_mm, two_sigma_mm and every measurement."""

    model_config = ConfigDict(allow_inf_nan=False, extra="allow")

    test: Literal["spat", "sphere", "articulated_location", "e_uni", "volumetric"]
    standard: str
    count: int = Field(description="points (spat, sphere), articulations or bar lengths")
    session_ids: list[int]
    parameter_set_id: int = Field(description="the set the points were computed with")
    point_ids: dict[str, list[int]] = Field(description="the points used, by session id")


class VerificationModel(Response):
    id: int
    kind: VerificationKind
    session_id: int = Field(description="the first session (the one it is stored under)")
    session_ids: list[int] = Field(description="every session the test used")
    parameter_set_id: int | None
    created: float = Field(description="unix seconds")
    result: Figures


class VerificationList(Paged):
    verifications: list[VerificationModel] = Field(description="oldest first")


def verification_payload(record: VerificationRecord) -> dict[str, Any]:
    return {**record.to_dict(), "session_ids": session_ids_of(record)}
