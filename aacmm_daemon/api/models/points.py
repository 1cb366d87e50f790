"""Points: live, captured, and the messages of the live streams."""

from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field

from aacmm_daemon.api.models.common import (
    Counts6,
    FiniteFloat,
    Id,
    Joints6,
    Joints6In,
    Paged,
    RequestBody,
    Response,
    Vector3,
    Vector3In,
)


class PointFields(Response):
    """A compensated probe-tip point in the arm's base frame."""

    x_mm: float = Field(description="probe tip x in mm")
    y_mm: float = Field(description="probe tip y in mm")
    z_mm: float = Field(description="probe tip z in mm")
    ijk: Vector3 | None = Field(
        default=None,
        description="unit vector (dimensionless) from the probe tip back along its shank "
        "towards the arm, in "
        "the base frame (I++ DME's IJK: it points out of the material); null only for points "
        "stored before the daemon reported it",
    )
    q_deg: Joints6
    seq: int = Field(description="the SAMPLE frame's sequence number (0..255)")
    device_time_us: int = Field(description="device clock at the sample, in microseconds")
    host_time: float = Field(description="host wall-clock time of the sample, unix seconds")
    parameter_set_id: int = Field(description="id of the parameter set that computed the point")
    counts: Counts6
    flags: int = Field(description="frame flags (bit 0 probe contact, 1-2 buttons, ...)")


class LivePoint(PointFields):
    """The newest live point and the arm's latest temperatures."""

    temperatures_c: list[float | None] | None = Field(
        default=None,
        description="the arm's latest sensor temperatures in °C (null: invalid sensor); null "
        "without TEMPERATURE reports (a protocol 1.0 arm, or before the first report)",
    )


class LatestPoint(LivePoint):
    """The newest live point, and whether it still shows where the arm is."""

    stale: bool = Field(
        description="true when the arm is not streaming or no frame has arrived for 0.5 s: "
        "the point may no longer be where the probe is"
    )
    age_ms: float = Field(description="milliseconds since the point's frame was received")


class CapturedPoint(PointFields):
    """A point stored in a session."""

    temperatures_c: list[float | None] | None = Field(
        default=None,
        description="the arm's sensor temperatures in °C when the point was stored (null: "
        "invalid sensor); null without TEMPERATURE reports",
    )

    id: int = Field(description="point id, unique across sessions, never reused")
    session_id: int
    source: Literal["trigger", "manual"] = Field(
        description="'trigger': a probe trigger; 'manual': POST .../points"
    )
    event_id: int | None = Field(description="the probe event id (trigger points)")
    boot_id: int | None = Field(description="the arm's boot id when the event was latched")
    arm_serial: str | None = Field(
        default=None,
        description="serial number of the arm that latched the event (trigger points); with "
        "boot_id it names the arm's boot",
    )
    reference_mm: Vector3 | None = Field(
        description="[x, y, z] in mm from a reference instrument; null when none was given"
    )
    note: str | None = Field(description="free-text annotation")
    created: float = Field(description="when the point was stored, unix seconds")


class PointList(Paged):
    points: list[CapturedPoint]


class CaptureRequest(RequestBody):
    """Capture the arm's current pose now."""

    reference_mm: Vector3In | None = Field(
        default=None,
        description="where a reference instrument (laser tracker, CMM) saw the probe tip, "
        "[x, y, z] in mm in the arm's base frame",
    )
    note: str | None = Field(default=None, max_length=4000, description="free-text annotation")


class NoteUpdate(RequestBody):
    note: str | None = Field(max_length=4000, description="the new note; null clears it")


class TriggerMessage(PointFields):
    """Stream message for a probe trigger (the point latched at the trigger instant)."""

    type: Literal["trigger"] = "trigger"
    event_id: int
    boot_id: int
    serial: str = Field(description="serial number of the arm that latched the event")
    replayed: bool = Field(description="re-sent by the arm after a reconnect")
    session_id: int | None = Field(description="the open session that stored it, if any")
    point_id: int | None = Field(description="the stored point's id, if stored")


class PointMessage(PointFields):
    type: Literal["point"] = "point"


class PointsMessage(Response):
    """WebSocket message for several points due at once (a full-rate client, or a backlog);
    a single due point comes as a PointMessage. Server-Sent Events send each point alone."""

    type: Literal["points"] = "points"
    points: list[PointMessage] = Field(description="the points in device-clock order")


class ButtonMessage(Response):
    type: Literal["button"] = "button"
    device_time_us: int = Field(description="device clock at the change, in microseconds")
    host_time: float = Field(description="host wall-clock time of the change, unix seconds")
    buttons: int = Field(description="new button state, bit 0 = button 1")
    changed: int = Field(description="mask of the buttons that changed")


STREAM_MESSAGES = (PointMessage, TriggerMessage, ButtonMessage)
"""What GET /v1/points/events sends, told apart by `type`."""

WEBSOCKET_MESSAGES = (*STREAM_MESSAGES, PointsMessage)
"""What WS /v1/points/stream sends: the same, and runs of points batched."""


class DeviceStatus(Response):
    """The link to the arm and its counters (more fields may appear, never fewer)."""

    model_config = ConfigDict(allow_inf_nan=False, extra="allow")

    state: str = Field(description="disconnected, connecting, handshake, streaming, backoff, ...")
    connected: bool = Field(description="true while the arm is streaming to the daemon")
    serial: str | None = Field(default=None, description="the arm's serial number")
    boot_id: int | None = Field(default=None, description="changes at every power-up")
    firmware: str | None = Field(description="firmware version 'major.minor.patch'")
    protocol_version: str | None = Field(description="wire protocol 'major.minor'")
    frames_received: int = Field(description="valid frames decoded since the daemon started")
    crc_errors: int = Field(description="frames dropped for a bad CRC")
    sequence_gaps: int = Field(description="frames missing according to their SEQ numbers")
    reconnects: int = Field(description="times the link came back after the first connection")
    frame_rate_hz: FiniteFloat = Field(description="SAMPLE frames per second, recent average")
    mode: Literal["emulator", "serial"] = Field(description="what the daemon is connected to")
    url: str = Field(description="the serial device or pyserial URL")
    active_parameter_set_id: Id = Field(description="the set compensating live points now")


class EmulatorPose(RequestBody):
    q_deg: Joints6In


class EmulatorPoseState(Response):
    q_deg: Joints6


class EmulatorTrigger(Response):
    event_id: int = Field(description="the probe event id the emulated arm latched")


class EmulatorTruth(Response):
    """Where the emulated probe tip really is (what a reference instrument would report)."""

    x_mm: float
    y_mm: float
    z_mm: float
