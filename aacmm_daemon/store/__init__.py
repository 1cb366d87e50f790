"""SQLite persistence: one owner thread, versioned migrations, durable synchronous writes."""

from aacmm_daemon.store.database import then
from aacmm_daemon.store.errors import (
    ConflictError,
    InvalidRecordError,
    MissingRecordError,
    StoreClosedError,
    StoreError,
    StoreFullError,
)
from aacmm_daemon.store.records import (
    POINT_SOURCES,
    Activation,
    CalibrationPoints,
    CalibrationRecord,
    ParameterRecord,
    PointRecord,
    Probe,
    Session,
    StoredPoint,
    VerificationRecord,
)
from aacmm_daemon.store.store import MAX_ARTEFACT_BYTES, Store

__all__ = [
    "MAX_ARTEFACT_BYTES",
    "POINT_SOURCES",
    "Activation",
    "CalibrationPoints",
    "CalibrationRecord",
    "ConflictError",
    "InvalidRecordError",
    "MissingRecordError",
    "ParameterRecord",
    "PointRecord",
    "Probe",
    "Session",
    "Store",
    "StoreClosedError",
    "StoreError",
    "StoreFullError",
    "StoredPoint",
    "VerificationRecord",
    "then",
]
