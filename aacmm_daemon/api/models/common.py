"""Shared pydantic building blocks: strict request bodies, finite numbers, fixed-length vectors.

Requests take bounded numbers (`...In` types): a length beyond a kilometre or an angle beyond ten
turns is a typo, and such values would overflow to infinity inside the kinematics. Responses
take any finite number, so that whatever the daemon has stored can always be read back.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

from aacmm_daemon.services.parameters import LENGTH_LIMIT_MM

ANGLE_LIMIT_DEG = 3600.0
"""Ten turns: any angle a client sends is within this (the encoders wrap at one turn)."""

FiniteFloat = Annotated[float, Field(allow_inf_nan=False)]
LengthIn = Annotated[
    float, Field(allow_inf_nan=False, ge=-LENGTH_LIMIT_MM, le=LENGTH_LIMIT_MM, description="mm")
]
PositiveLengthIn = Annotated[
    float, Field(allow_inf_nan=False, gt=0, le=LENGTH_LIMIT_MM, description="mm, > 0")
]
DiameterIn = Annotated[
    float, Field(allow_inf_nan=False, ge=0, le=LENGTH_LIMIT_MM, description="mm, >= 0")
]
AngleIn = Annotated[
    float,
    Field(allow_inf_nan=False, ge=-ANGLE_LIMIT_DEG, le=ANGLE_LIMIT_DEG, description="degrees"),
]
Vector3 = Annotated[
    list[FiniteFloat], Field(min_length=3, max_length=3, description="[x, y, z] in mm")
]
Vector3In = Annotated[
    list[LengthIn], Field(min_length=3, max_length=3, description="[x, y, z] in mm")
]
Joints6 = Annotated[
    list[FiniteFloat],
    Field(min_length=6, max_length=6, description="joint angles q1..q6 in degrees"),
]
Joints6In = Annotated[
    list[AngleIn], Field(min_length=6, max_length=6, description="joint angles q1..q6 in degrees")
]
Counts6 = Annotated[
    list[int], Field(min_length=6, max_length=6, description="raw encoder counts of joints 1..6")
]
Id = Annotated[int, Field(ge=1, le=2**63 - 1, description="a positive integer id")]
ONE_OF_SESSION_FIELDS = {"anyOf": [{"required": ["session_id"]}, {"required": ["session_ids"]}]}
"""Schema of the bodies that name their sessions either way (or both)."""


class RequestBody(BaseModel):
    """Request bodies: no type coercion, no NaN or infinity, no unknown (misspelt) fields."""

    model_config = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")


class Response(BaseModel):
    """Response bodies."""

    model_config = ConfigDict(allow_inf_nan=False)


class Paged(Response):
    """A page of a list (see the `limit` and `after` query parameters)."""

    next: str | None = Field(
        default=None,
        description="path and query of the next page (same filters, `after` the last item of "
        "this one); null on the last page",
    )
