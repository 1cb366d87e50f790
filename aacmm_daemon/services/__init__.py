"""Thin domain services between the HTTP layer and the store, pipeline and kinematics."""

from aacmm_daemon.services.calibration import CalibrationService
from aacmm_daemon.services.capture import CaptureService, CaptureStats
from aacmm_daemon.services.errors import (
    ActivationRefusedError,
    InvalidInputError,
    NoLivePointError,
    NotFoundError,
    ServiceError,
)
from aacmm_daemon.services.parameters import ParameterService
from aacmm_daemon.services.probes import ProbeService
from aacmm_daemon.services.verification import VerificationService

__all__ = [
    "ActivationRefusedError",
    "CalibrationService",
    "CaptureService",
    "CaptureStats",
    "InvalidInputError",
    "NoLivePointError",
    "NotFoundError",
    "ParameterService",
    "ProbeService",
    "ServiceError",
    "VerificationService",
]
