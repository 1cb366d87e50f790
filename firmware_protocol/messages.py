"""Protocol constants, message types, flag bits and one frozen dataclass per message."""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum, IntFlag
from typing import ClassVar

PROTOCOL_MAJOR = 1
PROTOCOL_MINOR = 1
SYNC = 0xA5
MAX_PAYLOAD = 64
FRAME_OVERHEAD = 6
MAX_FRAME = MAX_PAYLOAD + FRAME_OVERHEAD
JOINTS = 6
SERIAL_LENGTH = 16


class MessageType(IntEnum):
    """TYPE byte. Device -> host 0x01-0x7F, host -> device 0x80-0xFF."""

    IDENTIFY_REPLY = 0x01
    ACK = 0x02
    NAK = 0x03
    CLOCK = 0x04
    SAMPLE = 0x10
    PROBE_EVENT = 0x11
    BUTTON_EVENT = 0x12
    STATUS = 0x13
    IDENTIFY = 0x81
    START_STREAM = 0x82
    STOP_STREAM = 0x83
    GET_CLOCK = 0x84
    PING = 0x85
    RESEND_EVENTS = 0x86


class Flag(IntFlag):
    """Bits of the ``flags`` field of SAMPLE and PROBE_EVENT."""

    PROBE_CONTACT = 1 << 0
    BUTTON_1 = 1 << 1
    BUTTON_2 = 1 << 2
    ENCODER_ERROR_1 = 1 << 8
    ENCODER_ERROR_2 = 1 << 9
    ENCODER_ERROR_3 = 1 << 10
    ENCODER_ERROR_4 = 1 << 11
    ENCODER_ERROR_5 = 1 << 12
    ENCODER_ERROR_6 = 1 << 13
    SAMPLE_OVERRUN = 1 << 14
    REPLAY = 1 << 15


ENCODER_ERROR_SHIFT = 8
ENCODER_ERROR_MASK = 0x3F << ENCODER_ERROR_SHIFT


class NakError(IntEnum):
    """``error`` byte of NAK."""

    UNKNOWN_COMMAND = 1
    BAD_ARGUMENT = 2
    NOT_ALLOWED = 3
    EVENT_GONE = 4


class StreamState(IntEnum):
    """``state`` byte of STATUS."""

    IDLE = 0
    STREAMING = 1


@dataclass(frozen=True, slots=True)
class IdentifyReply:
    TYPE: ClassVar[MessageType] = MessageType.IDENTIFY_REPLY
    protocol_major: int
    protocol_minor: int
    firmware: tuple[int, int, int]
    max_rate_hz: int
    clock_hz: int
    boot_id: int
    serial: str
    counts_per_rev: tuple[int, ...]


@dataclass(frozen=True, slots=True)
class Ack:
    TYPE: ClassVar[MessageType] = MessageType.ACK
    acked_seq: int
    acked_type: int


@dataclass(frozen=True, slots=True)
class Nak:
    TYPE: ClassVar[MessageType] = MessageType.NAK
    acked_seq: int
    acked_type: int
    error: int


@dataclass(frozen=True, slots=True)
class Clock:
    TYPE: ClassVar[MessageType] = MessageType.CLOCK
    acked_seq: int
    clock: int


@dataclass(frozen=True, slots=True)
class Sample:
    TYPE: ClassVar[MessageType] = MessageType.SAMPLE
    time: int
    counts: tuple[int, ...]
    flags: int


@dataclass(frozen=True, slots=True)
class ProbeEvent:
    TYPE: ClassVar[MessageType] = MessageType.PROBE_EVENT
    event_id: int
    time: int
    counts: tuple[int, ...]
    flags: int


@dataclass(frozen=True, slots=True)
class ButtonEvent:
    TYPE: ClassVar[MessageType] = MessageType.BUTTON_EVENT
    time: int
    buttons: int
    changed: int


@dataclass(frozen=True, slots=True)
class Status:
    TYPE: ClassVar[MessageType] = MessageType.STATUS
    state: int
    joint_error_mask: int
    error_code: int
    overruns: int


@dataclass(frozen=True, slots=True)
class Identify:
    TYPE: ClassVar[MessageType] = MessageType.IDENTIFY


@dataclass(frozen=True, slots=True)
class StartStream:
    TYPE: ClassVar[MessageType] = MessageType.START_STREAM
    rate_hz: int


@dataclass(frozen=True, slots=True)
class StopStream:
    TYPE: ClassVar[MessageType] = MessageType.STOP_STREAM


@dataclass(frozen=True, slots=True)
class GetClock:
    TYPE: ClassVar[MessageType] = MessageType.GET_CLOCK


@dataclass(frozen=True, slots=True)
class Ping:
    TYPE: ClassVar[MessageType] = MessageType.PING


@dataclass(frozen=True, slots=True)
class ResendEvents:
    TYPE: ClassVar[MessageType] = MessageType.RESEND_EVENTS
    first_event_id: int
    count: int


@dataclass(frozen=True, slots=True)
class Unknown:
    """A CRC-valid frame of a type this side does not know (only with ``keep_unknown``).

    A device needs it to answer an unknown command with NAK 1.
    """

    type: int
    payload: bytes


DeviceMessage = IdentifyReply | Ack | Nak | Clock | Sample | ProbeEvent | ButtonEvent | Status
HostMessage = Identify | StartStream | StopStream | GetClock | Ping | ResendEvents
Message = DeviceMessage | HostMessage

MESSAGE_CLASSES: tuple[type, ...] = (
    IdentifyReply,
    Ack,
    Nak,
    Clock,
    Sample,
    ProbeEvent,
    ButtonEvent,
    Status,
    Identify,
    StartStream,
    StopStream,
    GetClock,
    Ping,
    ResendEvents,
)


def is_command(message_type: int) -> bool:
    """Host -> device types occupy the upper half of the TYPE space."""
    return message_type >= 0x80
