"""The device driver: serial transport, the host protocol core and its read loop, clock sync,
compensation, pipeline."""

from aacmm_daemon.driver.clocksync import ClockSync
from aacmm_daemon.driver.compensation import (
    ActiveModel,
    CompensationError,
    CompensationModel,
    Compensator,
)
from aacmm_daemon.driver.errorlog import LinkErrorRecord
from aacmm_daemon.driver.errors import (
    ArmFaultError,
    HandshakeError,
    IncompatibleDeviceError,
    LinkError,
    StaleLinkError,
    TransportError,
)
from aacmm_daemon.driver.events import EventLedger
from aacmm_daemon.driver.link import ArmLink
from aacmm_daemon.driver.pipeline import PointPipeline, Subscription
from aacmm_daemon.driver.points import ButtonChange, Point, PointBatch, StoredAt, TriggerEvent
from aacmm_daemon.driver.protocol import HostProtocol
from aacmm_daemon.driver.statistics import LinkState, LinkStats
from aacmm_daemon.driver.timing import LinkTiming, Reconnect
from aacmm_daemon.driver.transport import Transport

__all__ = [
    "ActiveModel",
    "ArmFaultError",
    "ArmLink",
    "ButtonChange",
    "ClockSync",
    "CompensationError",
    "CompensationModel",
    "Compensator",
    "EventLedger",
    "HandshakeError",
    "HostProtocol",
    "IncompatibleDeviceError",
    "LinkError",
    "LinkErrorRecord",
    "LinkState",
    "LinkStats",
    "LinkTiming",
    "Point",
    "PointBatch",
    "PointPipeline",
    "Reconnect",
    "StaleLinkError",
    "StoredAt",
    "Subscription",
    "Transport",
    "TransportError",
    "TriggerEvent",
]
