"""Capture sessions and the artefact each one measures.

The session kind says what the points are for, and the artefact gives the calibrated figures
the calibration and verification need. A session is one placement of its artefact: two
sessions are never assumed to share a position, even when they name the same cone or bar.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import ConfigDict, Field, ValidationInfo, WithJsonSchema, field_validator

from aacmm_daemon.api.models.common import (
    DiameterIn,
    Paged,
    PositiveLengthIn,
    RequestBody,
    Response,
)

SessionKind = Literal["free", "reference", "cone", "spat", "length_bar", "sphere", "location"]

KIND_DESCRIPTION = """\
What the session's points are, and which artefact they touch:

- `free` (default): anything; `artefact` is any JSON object (not interpreted). Points with a
  `reference_mm` count as reference points in a calibration.
- `reference`: probe points measured by a reference instrument (each capture gives
  `reference_mm`); `artefact` optional, `{"id": <instrument>}`. Calibration: reference points.
- `cone`: one conical seat touched in many articulations; `artefact` `{"id"}`. Calibration:
  a fixed point (position unknown). Verification: `spat`. Probe calibration.
- `spat`: the same as `cone`, recorded for the single-point articulation test.
- `length_bar`: a calibrated bar with a seat at each end; `artefact` `{"id", "length_mm",
  "ends"}`. Touch both ends, end `ends[0]` first: each point is assigned to the end it lies at
  (the ends are `length_mm` apart, far more than any arm error). Calibration: two fixed points
  and their distance. Verification: `length` (E_Uni) and `volumetric`, pairing the k-th touch
  of each end.
- `sphere`: probe-ball centres on a calibrated sphere touched from outside; `artefact` `{"id",
  "diameter_mm", "ball_diameter_mm"}` (ball default: the active probe's), stored with
  `center_radius_mm` = (diameter + ball diameter) / 2. Calibration: a sphere (centre unknown).
  Verification: `sphere` (P_Size, P_Form).
- `location`: the same artefact as `sphere`, one articulation of the ISO 10360-12 L_Dia test
  (verification `location` over one session per articulation).
"""

ArtefactId = Annotated[
    str,
    Field(
        min_length=1,
        max_length=64,
        pattern=r"^[A-Za-z0-9][A-Za-z0-9._:-]*$",
        description="artefact identifier: letters, digits and . _ : -",
    ),
]


class Traced(RequestBody):
    """Traceability fields any artefact (or reference instrument) may carry."""

    certificate: str | None = Field(
        default=None, max_length=200, description="calibration certificate id, kept in reports"
    )
    uncertainty_mm: float | None = Field(
        default=None,
        gt=0.0,
        le=100.0,
        description="standard uncertainty, mm: of each reference coordinate (reference), of a "
        "seating (cone, spat), of the length (length_bar), of a sphere point (sphere); "
        "weights the calibration",
    )
    temperature_c: float | None = Field(
        default=None,
        ge=-50.0,
        le=100.0,
        description="artefact temperature when measured, degrees Celsius",
    )


class ReferenceArtefact(Traced):
    """`reference` sessions: which instrument gave the references."""

    id: ArtefactId | None = Field(default=None, description="the reference instrument")


class SeatArtefact(Traced):
    """`cone` and `spat` sessions: one conical seat."""

    id: ArtefactId = Field(description="the seat, e.g. 'cone-A'")


class LengthBarArtefact(Traced):
    """`length_bar` sessions: a calibrated bar between two seats."""

    id: ArtefactId = Field(description="the bar, e.g. 'bar-600'")
    length_mm: PositiveLengthIn = Field(description="calibrated distance between the two seats, mm")
    ends: list[ArtefactId] | None = Field(
        default=None,
        min_length=2,
        max_length=2,
        description="the two seats' ids; default [<id>-a, <id>-b]; touch ends[0] first",
    )

    @field_validator("ends")
    @classmethod
    def _distinct(cls, ends: list[str] | None) -> list[str] | None:
        if ends is not None and ends[0] == ends[1]:
            raise ValueError("the two ends need different ids")
        return ends


class SphereArtefact(Traced):
    """`sphere` and `location` sessions: a calibrated sphere touched from outside."""

    id: ArtefactId = Field(description="the sphere, e.g. 'S1'")
    diameter_mm: PositiveLengthIn = Field(description="calibrated sphere diameter, mm")
    ball_diameter_mm: DiameterIn | None = Field(
        default=None,
        description="probe ball diameter, mm (0: a point probe); default: the active probe's",
    )


ARTEFACT_MODELS: dict[str, type[RequestBody] | None] = {
    "free": None,
    "reference": ReferenceArtefact,
    "cone": SeatArtefact,
    "spat": SeatArtefact,
    "length_bar": LengthBarArtefact,
    "sphere": SphereArtefact,
    "location": SphereArtefact,
}
ARTEFACT_SCHEMAS = (ReferenceArtefact, SeatArtefact, LengthBarArtefact, SphereArtefact)
"""Registered as OpenAPI components by the app, so `artefact` can refer to them."""

_ARTEFACT_SCHEMA = {
    "anyOf": [
        *({"$ref": f"#/components/schemas/{m.__name__}"} for m in ARTEFACT_SCHEMAS),
        {"type": "object", "description": "kind 'free': any object"},
        {"type": "null"},
    ],
    "description": "the artefact, validated by kind (see `kind`)",
}


def _artefact_rule(kind: str, model: type[RequestBody] | None) -> dict[str, Any]:
    """JSON Schema `if kind is K then artefact is K's artefact`, as the validator checks it."""
    then: dict[str, Any] = {"properties": {"artefact": {"type": ["object", "null"]}}}
    if model is not None:
        ref = {"$ref": f"#/components/schemas/{model.__name__}"}
        if kind == "reference":
            then = {"properties": {"artefact": {"anyOf": [ref, {"type": "null"}]}}}
        else:
            then = {"properties": {"artefact": ref}, "required": ["artefact"]}
    return {"if": {"properties": {"kind": {"const": kind}}, "required": ["kind"]}, "then": then}


class SessionCreate(RequestBody):
    model_config = ConfigDict(
        json_schema_extra={
            "allOf": [_artefact_rule(kind, model) for kind, model in ARTEFACT_MODELS.items()]
        }
    )

    name: str = Field(min_length=1, max_length=200, description="what the session is for")
    kind: SessionKind = Field(default="free", description=KIND_DESCRIPTION)
    artefact: Annotated[dict[str, Any] | None, WithJsonSchema(_ARTEFACT_SCHEMA)] = Field(
        default=None,
        validate_default=True,
        description="the artefact measured, e.g. {'id': 'bar-600', 'length_mm': 600.004}",
    )

    @field_validator("artefact")
    @classmethod
    def _artefact_of_kind(
        cls, artefact: dict[str, Any] | None, info: ValidationInfo
    ) -> dict[str, Any] | None:
        """Checked against the kind's model (also when left out: `validate_default`); errors
        are located at body.artefact.<field>."""
        kind = info.data.get("kind")
        model = ARTEFACT_MODELS.get(kind) if kind is not None else None
        if model is None:
            return artefact
        if artefact is None:
            if kind == "reference":
                return None
            raise ValueError(f"a {kind} session needs its artefact (see the kind's description)")
        checked = model.model_validate(artefact).model_dump()
        for key in Traced.model_fields:
            if checked.get(key) is None:
                checked.pop(key, None)
        if kind == "length_bar" and checked["ends"] is None:
            checked["ends"] = [f"{checked['id']}-a", f"{checked['id']}-b"]
        return checked


class SessionModel(Response):
    """A capture session; probe triggers go to the newest session that is still open."""

    id: int
    name: str
    kind: str = Field(description="see POST /v1/sessions")
    artefact: dict[str, Any] | None = Field(
        description="as created, with defaults filled in (length-bar ends; sphere "
        "ball_diameter_mm and center_radius_mm)"
    )
    created: float = Field(description="unix seconds")
    closed_at: float | None = Field(description="unix seconds; null while open")
    closed: bool
    point_count: int


class SessionList(Paged):
    sessions: list[SessionModel]
