"""What the store hands out and takes in: frozen dataclasses with a JSON-ready `to_dict()`."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from aacmm_daemon.store import values
from aacmm_daemon.store.errors import InvalidRecordError

POINT_SOURCES = ("trigger", "manual")


def _plain(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_plain(item) for item in value]
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value


class _Record:
    """Shared `to_dict`: every field, tuples as lists, nested dicts copied."""

    def to_dict(self) -> dict[str, Any]:
        return {
            f.name: _plain(getattr(self, f.name))
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
        }


@dataclass(frozen=True)
class Session(_Record):
    id: int
    name: str
    kind: str
    artefact: dict[str, Any] | None
    created: float
    closed_at: float | None
    point_count: int

    @property
    def closed(self) -> bool:
        return self.closed_at is not None

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "closed": self.closed}


def _temperatures(value: Any) -> tuple[float | None, ...] | None:
    if value is None:
        return None
    try:
        readings = tuple(None if v is None else float(v) for v in value)
    except (TypeError, ValueError):
        raise InvalidRecordError("temperatures_c must be a list of °C values or nulls") from None
    if len(readings) > 16 or any(v is not None and not math.isfinite(v) for v in readings):
        raise InvalidRecordError("temperatures_c: at most 16 finite °C values")
    return readings


@dataclass(frozen=True)
class PointRecord(_Record):
    """A point to capture. Construction checks and normalises every field (numpy welcome)."""

    source: str
    seq: int
    counts: tuple[int, ...]
    q_deg: tuple[float, ...]
    device_time_us: int
    host_time: float
    x_mm: float
    y_mm: float
    z_mm: float
    parameter_set_id: int
    event_id: int | None = None
    boot_id: int | None = None
    reference_mm: tuple[float, ...] | None = None
    note: str | None = None
    flags: int = 0
    ijk: tuple[float, ...] | None = None
    """Probe direction (unit, tip towards the arm); None for points stored without one."""
    temperatures_c: tuple[float | None, ...] | None = None
    """The arm's sensor temperatures (°C, None: invalid) when the point was taken."""
    arm_serial: str | None = None
    """The serial of the arm whose probe event this is: with boot_id it names the boot."""

    def __post_init__(self) -> None:
        if self.source not in POINT_SOURCES:
            raise InvalidRecordError(
                f"source must be one of {', '.join(POINT_SOURCES)}, got {self.source!r}"
            )
        checked = {
            "seq": values.integer("seq", self.seq),
            "counts": values.integers("counts", self.counts, 6),
            "q_deg": values.vector("q_deg", self.q_deg, 6),
            "device_time_us": values.integer("device_time_us", self.device_time_us),
            "host_time": values.real("host_time", self.host_time),
            "x_mm": values.real("x_mm", self.x_mm),
            "y_mm": values.real("y_mm", self.y_mm),
            "z_mm": values.real("z_mm", self.z_mm),
            "parameter_set_id": values.integer("parameter_set_id", self.parameter_set_id),
            "event_id": values.optional_integer("event_id", self.event_id),
            "boot_id": values.optional_integer("boot_id", self.boot_id),
            "reference_mm": None
            if self.reference_mm is None
            else values.vector("reference_mm", self.reference_mm, 3),
            "note": values.optional_text("note", self.note),
            "flags": values.integer("flags", self.flags),
            "ijk": None if self.ijk is None else values.vector("ijk", self.ijk, 3),
            "temperatures_c": _temperatures(self.temperatures_c),
            "arm_serial": None
            if self.arm_serial is None
            else values.text("arm_serial", self.arm_serial, empty=True),
        }
        for name, value in checked.items():
            object.__setattr__(self, name, value)

    @staticmethod
    def from_dict(data: Mapping[str, Any]) -> PointRecord:
        """Build from a mapping (a request body, `asdict` of a pipeline point plus extras)."""
        if not isinstance(data, Mapping):
            raise InvalidRecordError(f"a point must be a mapping, got {type(data).__name__}")
        known = {f.name for f in dataclasses.fields(PointRecord)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise InvalidRecordError(f"unknown point field(s): {', '.join(unknown)}")
        required = {
            f.name
            for f in dataclasses.fields(PointRecord)
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
        }
        missing = sorted(required - set(data))
        if missing:
            raise InvalidRecordError(f"missing point field(s): {', '.join(missing)}")
        return PointRecord(**data)

    @staticmethod
    def coerce(record: PointRecord | Mapping[str, Any]) -> PointRecord:
        """A stored point is a record too: passing one copies it (into another session)."""
        return record if isinstance(record, PointRecord) else PointRecord.from_dict(record)


@dataclass(frozen=True, kw_only=True)
class StoredPoint(PointRecord):
    """A captured point: the record plus its identity and the time it was stored.

    Only the store builds these, from records checked on the way in, so reading thousands of
    points back does not pay for the checks again.
    """

    id: int
    session_id: int
    created: float

    def __post_init__(self) -> None:
        pass

    def to_dict(self) -> dict[str, Any]:
        record = super().to_dict()
        return {"id": record.pop("id"), "session_id": record.pop("session_id"), **record}


@dataclass(frozen=True)
class ParameterRecord(_Record):
    id: int
    parameters: dict[str, Any]
    source: str
    notes: str
    created: float
    calibration_id: int | None
    active: bool


@dataclass(frozen=True)
class Activation(_Record):
    id: int
    parameter_set_id: int
    activated: float


@dataclass(frozen=True)
class CalibrationRecord(_Record):
    id: int
    report: dict[str, Any]
    created: float
    parameter_set_id: int | None
    session_ids: tuple[int, ...]
    validation_session_ids: tuple[int, ...]


@dataclass(frozen=True)
class VerificationRecord(_Record):
    id: int
    session_id: int
    parameter_set_id: int | None
    kind: str
    result: dict[str, Any]
    created: float


@dataclass(frozen=True)
class Probe(_Record):
    id: int
    name: str
    offset_mm: tuple[float, float, float]
    ball_diameter_mm: float
    created: float
    updated: float
    active: bool
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Stylus direction in frame 6, from the arm towards the tip (unit)."""


@dataclass(frozen=True, eq=False)
class CalibrationPoints:
    """A session's points as a calibration reads them: ids, joint angles, references (NaN rows
    where a point has none)."""

    ids: tuple[int, ...]
    q_deg: np.ndarray
    reference_mm: np.ndarray
    referenced: np.ndarray
    temperatures_c: tuple[tuple[float | None, ...] | None, ...] = ()
    """Per point: the arm's sensor temperatures when it was taken (°C, None: not known)."""

    def __len__(self) -> int:
        return len(self.ids)
