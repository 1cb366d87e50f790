"""Calibration requests and reports (the report JSON of docs/interfaces.md plus its ids)."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, model_validator

from aacmm_daemon.api.models.common import ONE_OF_SESSION_FIELDS, Id, Paged, RequestBody, Response
from aacmm_daemon.api.models.parameters import ParameterSetDocument
from aacmm_daemon.kinematics import PARAMETER_NAMES
from aacmm_daemon.kinematics.error_model import EXTENSION_NAMES
from aacmm_daemon.store import CalibrationRecord

ParameterName = Literal[(*PARAMETER_NAMES, *EXTENSION_NAMES)]  # type: ignore[valid-type]
MODEL_PATTERN = r"^dh(\+(harmonics|compliance|thermal))*$"


SessionIds = Annotated[list[Id], Field(min_length=1, max_length=200)]
EncoderStep = Annotated[float, Field(ge=0.0, le=360.0)]


class CalibrationRequest(RequestBody):
    """The sessions to fit (any mix of kinds) and, optionally, sessions to validate on.

    `session_id` and `session_ids` may be combined (so may the validation pair); a session
    cannot be both fitted and used for validation.
    """

    model_config = ConfigDict(json_schema_extra=ONE_OF_SESSION_FIELDS)

    session_id: Id | None = Field(
        default=None, description="a session to fit (the single-session form)"
    )
    session_ids: SessionIds | None = Field(
        default=None,
        description="sessions to fit, of any kinds: reference (and free) sessions give "
        "reference points, cone/spat sessions fixed points, length_bar sessions two fixed "
        "points and their calibrated distance, sphere/location sessions spheres",
    )
    validation_session_id: Id | None = Field(
        default=None,
        description="session of independent observations, used for the report's "
        "'validation' figures and for the activation check",
    )
    validation_session_ids: SessionIds | None = Field(
        default=None, description="several validation sessions, of any kinds"
    )
    free: list[ParameterName] | None = Field(
        default=None,
        max_length=len(PARAMETER_NAMES) + len(EXTENSION_NAMES),
        description="parameters to identify; default: the paper's 25 and the terms of the "
        "model's blocks, minus the ones found linearly dependent (and, with artefacts only, "
        "minus those a rigid motion of the whole arm leaves unobservable, e.g. theta1 and d1)",
    )
    model: str | None = Field(
        default=None,
        pattern=MODEL_PATTERN,
        max_length=64,
        examples=["dh+harmonics", "dh+harmonics+compliance"],
        description="error model to identify: 'dh' and optional blocks joined with '+' "
        "(harmonics, compliance, thermal); default: the blocks of the active set",
    )
    temperatures_c: list[Annotated[float, Field(ge=-40.0, le=85.0)]] | None = Field(
        default=None,
        min_length=1,
        max_length=32,
        description="temperatures the sessions were taken at, °C, one per sensor (one value: "
        "every link); the thermal block refers the identified lengths to its reference "
        "temperature",
    )

    robust: Literal["off", "huber", "auto"] = Field(
        default="auto",
        description="off: plain least squares; huber: Huber IRLS with a MAD scale and outlier "
        "rejection (weight 0 beyond the chi-square rule); auto: robust only when some point "
        "is beyond the rejection rule",
    )
    reference_uncertainty_mm: float | None = Field(
        default=None,
        gt=0.0,
        le=100.0,
        description="standard uncertainty of the reference instrument, mm, for reference "
        "points whose session's artefact states none (default 0.005)",
    )
    operator: str | None = Field(
        default=None, max_length=200, description="who ran the calibration (kept in the report)"
    )
    joint_resolution_deg: (
        EncoderStep | Annotated[list[EncoderStep], Field(min_length=6, max_length=6)] | None
    ) = Field(
        default=None,
        description="encoder step of the joints, degrees (360 / counts per revolution; one "
        "value, or one per joint; 0: none): the outlier rule allows each point the scatter "
        "its joint angles' quantization gives it; default: the connected arm's",
    )

    @model_validator(mode="after")
    def _sessions(self) -> CalibrationRequest:
        if not self.fit_ids():
            raise ValueError("give the sessions to fit: session_id or session_ids")
        both = set(self.fit_ids()) & set(self.validation_ids())
        if both:
            raise ValueError(
                f"session(s) {sorted(both)} cannot be both fitted and used for validation"
            )
        return self

    def fit_ids(self) -> list[int]:
        return _merged(self.session_id, self.session_ids)

    def validation_ids(self) -> list[int]:
        return _merged(self.validation_session_id, self.validation_session_ids)


def _merged(single: int | None, many: list[int] | None) -> list[int]:
    return list(dict.fromkeys([*([] if single is None else [single]), *(many or [])]))


class Axis(Response):
    max_mm: float = Field(description="signed error of largest magnitude, mm")
    std_mm: float = Field(description="standard deviation, mm")
    mean_abs_mm: float = Field(description="mean absolute error, mm")
    rms_mm: float = Field(description="root mean square, mm")


class Stats(Response):
    x: Axis
    y: Axis
    z: Axis
    distance: Axis = Field(description="statistics of |measured - reference|")


class Residuals(Response):
    """Every probe point's error (from its reference, seat, or sphere surface), before and after.

    `by_kind` adds each observation kind's own figures (per seat, per bar length, per sphere)."""

    before: Stats = Field(description="with the starting (active) parameter set")
    after: Stats = Field(description="with the identified parameter set")
    poses: int | None = Field(default=None, description="poses the figures are over")
    by_kind: dict[str, Any] | None = Field(
        default=None,
        description="per kind: fixed_points, distances, spheres, reference_points (mm)",
    )


class Dependency(Response):
    model_config = ConfigDict(extra="allow")

    parameters: list[str]
    relation: str


class Contribution(Response):
    session_id: int
    kind: str = Field(description="the session's kind")
    observation: Literal["reference_points", "fixed_point", "distance", "sphere"]
    id: str | None = Field(
        description="the observation's id in the observation set: <artefact id>@s<session id> "
        "(a bar's ends are <end id>@s<session id>)"
    )
    points: int = Field(description="points used (0 for a distance, which uses its two ends)")


class CalibrationReport(Response):
    """The identification report, stored; `parameter_set_id` is the candidate set (inactive)."""

    model_config = ConfigDict(extra="allow")

    id: int = Field(description="calibration id")
    parameter_set_id: int | None = Field(description="the identified set, stored inactive")
    nominal_parameter_set_id: int | None = Field(
        description="the active set the identification started from"
    )
    session_id: int = Field(description="the first fitted session")
    validation_session_id: int | None = Field(description="the first validation session")
    session_ids: list[int] = Field(description="every fitted session")
    validation_session_ids: list[int] = Field(description="every validation session")
    observations: list[Contribution] = Field(
        default_factory=list, description="what each fitted session contributed"
    )
    created: float = Field(description="unix seconds")
    parameters: ParameterSetDocument
    free: list[str]
    fixed: list[str] = Field(description="held at the starting value: linearly dependent")
    rank: int
    parameter_count: int
    singular_values: list[float] = Field(
        description="of the identification Jacobian with its columns scaled to unit norm, "
        "divided by the square root of the equation count (dimensionless, largest first); "
        "values near zero are the linear dependencies"
    )
    dependencies: list[Dependency]
    residuals: Residuals
    validation: Residuals | None = Field(
        default=None, description="on the validation session, when one was given"
    )
    warnings: list[ReportWarning] = Field(default_factory=list)
    points: list[ReportPoint] = Field(default_factory=list)
    covariance: Covariance | None = Field(default=None)
    predicted_error_mm: PredictedError | None = Field(
        default=None, description="over the workspace sample stated in its 'workspace' entry"
    )


class ReportWarning(Response):
    model_config = ConfigDict(extra="allow")

    code: Literal["weak_identifiability", "few_poses", "outliers", "inconsistent_weights"]
    message: str = Field(description="what is wrong and what to do about it")


class ReportPoint(Response):
    model_config = ConfigDict(extra="allow")

    index: int = Field(description="position among the calibration's points")
    session_id: int | None
    point_id: int | None = Field(description="the stored point (DELETE it and refit)")
    residual_mm: list[float] = Field(description="[dx, dy, dz] after the fit, mm")
    weight: float = Field(description="robust weight (unitless): 1 normal, 0 rejected")
    outlier: bool


class Covariance(Response):
    model_config = ConfigDict(extra="allow")

    parameters: list[str] = Field(description="the identified parameters, in matrix order")
    matrix_mm_deg: list[list[float]] = Field(description="covariance in mm and degrees")


class PredictedError(Response):
    model_config = ConfigDict(extra="allow")

    rms: float = Field(description="rms propagated point uncertainty over the workspace, mm")
    max: float = Field(description="largest propagated point uncertainty there, mm")


class CalibrationList(Paged):
    calibrations: list[CalibrationReport]


def report_payload(record: CalibrationRecord) -> dict[str, Any]:
    """A stored calibration as the report JSON with its ids."""
    return {
        **record.report,
        "id": record.id,
        "parameter_set_id": record.parameter_set_id,
        "nominal_parameter_set_id": record.report.get("nominal_parameter_set_id"),
        "session_id": record.session_ids[0] if record.session_ids else None,
        "validation_session_id": (
            record.validation_session_ids[0] if record.validation_session_ids else None
        ),
        "session_ids": list(record.session_ids),
        "validation_session_ids": list(record.validation_session_ids),
        "created": record.created,
    }
