"""Payload layouts, validated encoding and decoding of single frames.

One table (``_LAYOUTS``) drives the struct format, the range checks and the decoders, so the
byte layout is written down exactly once in Python (SPEC.md is the normative copy).
"""

from __future__ import annotations

import operator
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from firmware_protocol.crc import crc16
from firmware_protocol.messages import (
    FRAME_OVERHEAD,
    JOINTS,
    MAX_PAYLOAD,
    SERIAL_LENGTH,
    SYNC,
    TEMPERATURE_SENSORS,
    Ack,
    ButtonEvent,
    Clock,
    GetClock,
    Identify,
    IdentifyReply,
    Message,
    MessageType,
    Nak,
    Ping,
    ProbeEvent,
    ResendEvents,
    Sample,
    SetTemperatureReports,
    StartStream,
    Status,
    StopStream,
    Temperature,
)


class EncodeError(ValueError):
    """A message field cannot be put on the wire (wrong type, out of range, bad length)."""


class FrameError(ValueError):
    """Bytes are not exactly one valid frame."""


class Frame(NamedTuple):
    seq: int
    message: Message


_RANGES = {
    "B": ("u8", 0xFF),
    "h": ("i16", 0x7FFF),
    "H": ("u16", 0xFFFF),
    "I": ("u32", 0xFFFFFFFF),
    "Q": ("u64", 2**64 - 1),
}
_SERIAL = f"{SERIAL_LENGTH}s"


@dataclass(frozen=True, slots=True)
class _Field:
    name: str | None  # None: a reserved byte, sent as 0 and ignored on receipt
    code: str  # struct code: B H I Q, "16s" for the serial, "x" for reserved
    count: int = 1
    minimum: int = 0


@dataclass(frozen=True, slots=True)
class _Layout:
    cls: type
    fields: tuple[_Field, ...]
    packer: struct.Struct
    build: Callable[[tuple[Any, ...]], Message]


def _decode_serial(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("ascii", errors="replace")


def _flat(cls: type) -> Callable[[tuple[Any, ...]], Message]:
    return lambda values: cls(*values)


_COUNTS = _Field("counts", "I", JOINTS)
_BUILDERS: dict[type, Callable[[tuple[Any, ...]], Message]] = {
    IdentifyReply: lambda v: IdentifyReply(
        v[0], v[1], (v[2], v[3], v[4]), v[5], v[6], v[7], _decode_serial(v[8]), v[9:15]
    ),
    Sample: lambda v: Sample(v[0], v[1:7], v[7]),
    ProbeEvent: lambda v: ProbeEvent(v[0], v[1], v[2:8], v[8]),
    Temperature: lambda v: Temperature(v[0], v[1], v[2], v[3:]),
}

_FIELDS: dict[type, tuple[_Field, ...]] = {
    IdentifyReply: (
        _Field("protocol_major", "B"),
        _Field("protocol_minor", "B"),
        _Field("firmware", "B", 3),
        _Field(None, "x"),
        _Field("max_rate_hz", "H"),
        _Field("clock_hz", "I", minimum=1),
        _Field("boot_id", "I"),
        _Field("serial", _SERIAL),
        _Field("counts_per_rev", "I", JOINTS, minimum=1),
    ),
    Ack: (_Field("acked_seq", "B"), _Field("acked_type", "B")),
    Nak: (_Field("acked_seq", "B"), _Field("acked_type", "B"), _Field("error", "B")),
    Clock: (_Field("acked_seq", "B"), _Field("clock", "Q")),
    Sample: (_Field("time", "I"), _COUNTS, _Field("flags", "H")),
    ProbeEvent: (_Field("event_id", "I"), _Field("time", "I"), _COUNTS, _Field("flags", "H")),
    ButtonEvent: (_Field("time", "I"), _Field("buttons", "B"), _Field("changed", "B")),
    Status: (
        _Field("state", "B"),
        _Field("joint_error_mask", "B"),
        _Field("error_code", "H"),
        _Field("overruns", "I"),
    ),
    Temperature: (
        _Field("time", "I"),
        _Field("count", "B"),
        _Field(None, "x"),
        _Field("valid_mask", "H"),
        _Field("centi_celsius", "h", TEMPERATURE_SENSORS, minimum=-0x8000),
    ),
    Identify: (),
    StartStream: (_Field("rate_hz", "H"),),
    StopStream: (),
    GetClock: (),
    Ping: (),
    ResendEvents: (_Field("first_event_id", "I"), _Field("count", "H")),
    SetTemperatureReports: (_Field("interval_ms", "H"),),
}


def _struct_for(fields: tuple[_Field, ...]) -> struct.Struct:
    return struct.Struct(
        "<" + "".join(f.code if f.count == 1 else f"{f.count}{f.code}" for f in fields)
    )


_LAYOUTS: dict[type, _Layout] = {
    cls: _Layout(cls, fields, _struct_for(fields), _BUILDERS.get(cls, _flat(cls)))
    for cls, fields in _FIELDS.items()
}

PAYLOAD_LENGTH: dict[MessageType, int] = {
    layout.cls.TYPE: layout.packer.size for layout in _LAYOUTS.values()
}
"""Fixed payload length (LEN) of every message type."""

# type byte -> (payload length, unpack_from, builder): the decoders' hot-path table.
DECODERS: dict[int, tuple[int, Callable[..., tuple[Any, ...]], Callable[..., Message]]] = {
    int(layout.cls.TYPE): (layout.packer.size, layout.packer.unpack_from, layout.build)
    for layout in _LAYOUTS.values()
}


def _integer(owner: str, value: Any, code: str, minimum: int) -> int:
    try:
        number = operator.index(value)
    except TypeError:
        raise EncodeError(f"{owner} must be an integer, got {value!r}") from None
    name, maximum = _RANGES[code]
    if not minimum <= number <= maximum:
        raise EncodeError(f"{owner} = {number} is outside {name} range {minimum}..{maximum}")
    return number


def _serial_bytes(owner: str, value: Any) -> bytes:
    if not isinstance(value, str):
        raise EncodeError(f"{owner} must be a str, got {value!r}")
    if len(value) > SERIAL_LENGTH or not all(" " <= ch <= "~" for ch in value):
        raise EncodeError(
            f"{owner} = {value!r} must be at most {SERIAL_LENGTH} printable ASCII characters"
        )
    return value.encode("ascii")


def _flatten(message: Message, layout: _Layout) -> list[Any]:
    values: list[Any] = []
    cls_name = layout.cls.__name__
    for field in layout.fields:
        if field.name is None:
            continue
        owner = f"{cls_name}.{field.name}"
        value = getattr(message, field.name)
        if field.code == _SERIAL:
            values.append(_serial_bytes(owner, value))
        elif field.count == 1:
            values.append(_integer(owner, value, field.code, field.minimum))
        else:
            try:
                items = list(value)
            except TypeError:
                raise EncodeError(f"{owner} must be a sequence of {field.count} integers") from None
            if len(items) != field.count:
                raise EncodeError(f"{owner} must have {field.count} values, got {len(items)}")
            values.extend(
                _integer(f"{owner}[{i}]", item, field.code, field.minimum)
                for i, item in enumerate(items)
            )
    return values


def frame_bytes(message_type: int, seq: int, payload: bytes) -> bytes:
    """Wrap an already packed payload; also used to build unknown-type frames in tests."""
    if not 0 <= message_type <= 0xFF or not 0 <= seq <= 0xFF or len(payload) > MAX_PAYLOAD:
        raise EncodeError("frame needs TYPE and SEQ in 0..255 and at most 64 payload bytes")
    body = bytes((len(payload), seq, message_type)) + payload
    return bytes((SYNC,)) + body + crc16(body).to_bytes(2, "little")


def encode(message: Message, seq: int) -> bytes:
    """One whole frame for ``message`` with sequence number ``seq`` (0..255)."""
    layout = _LAYOUTS.get(type(message))
    if layout is None:
        raise EncodeError(f"{message!r} is not a protocol message")
    seq = _integer("seq", seq, "B", 0)
    payload = layout.packer.pack(*_flatten(message, layout))
    return frame_bytes(layout.cls.TYPE, seq, payload)


def decode_payload(message_type: int, payload: bytes) -> Message:
    """Message from TYPE and payload; FrameError for an unknown type or a wrong length."""
    entry = DECODERS.get(message_type)
    if entry is None:
        raise FrameError(f"unknown message type 0x{message_type:02X}")
    length, unpack_from, build = entry
    if len(payload) != length:
        raise FrameError(
            f"{MessageType(message_type).name} needs {length} payload bytes, got {len(payload)}"
        )
    return build(unpack_from(payload, 0))


def decode_frame(data: bytes) -> Frame:
    """Strictly decode exactly one frame (for vectors and tests; streams use StreamDecoder)."""
    if len(data) < FRAME_OVERHEAD or data[0] != SYNC:
        raise FrameError("a frame starts with SYNC 0xA5 and is at least 6 bytes long")
    length = data[1]
    if length > MAX_PAYLOAD or len(data) != length + FRAME_OVERHEAD:
        raise FrameError(f"LEN {length} does not match a {len(data)}-byte frame")
    stored = int.from_bytes(data[-2:], "little")
    computed = crc16(data[1:-2])
    if stored != computed:
        raise FrameError(f"CRC 0x{stored:04X} stored, 0x{computed:04X} computed")
    return Frame(data[2], decode_payload(data[3], bytes(data[4:-2])))
