"""SQLite persistence: one owner thread, versioned migrations, durable synchronous writes."""

from aacmm_daemon.store.errors import (
    ConflictError,
    InvalidRecordError,
    MissingRecordError,
    StoreClosedError,
    StoreError,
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
from aacmm_daemon.store.store import Store

__all__ = [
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
    "StoredPoint",
    "VerificationRecord",
]
