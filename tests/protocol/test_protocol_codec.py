"""Encoding, decoding and validation of single frames."""

from __future__ import annotations

import binascii
import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from protocol_strategies import DETERMINISTIC, MESSAGE_STRATEGIES, messages

import firmware_protocol
from firmware_protocol import (
    MAX_FRAME,
    PAYLOAD_LENGTH,
    SAMPLE_RECORD,
    SYNC,
    Ack,
    EncodeError,
    Flag,
    Frame,
    FrameError,
    IdentifyReply,
    MessageType,
    Ping,
    ProbeEvent,
    Sample,
    StartStream,
    crc16,
    crc16_rows,
    decode_frame,
    decode_payload,
    encode,
    encode_samples,
)
from firmware_protocol.codec import frame_bytes
from firmware_protocol.messages import MESSAGE_CLASSES

ARCHITECTURE_NAMES = [
    "PROTOCOL_MAJOR",
    "PROTOCOL_MINOR",
    "SYNC",
    "MessageType",
    "Flag",
    "IdentifyReply",
    "Ack",
    "Nak",
    "Clock",
    "Sample",
    "ProbeEvent",
    "ButtonEvent",
    "Status",
    "Identify",
    "StartStream",
    "StopStream",
    "GetClock",
    "Ping",
    "ResendEvents",
    "encode",
    "Frame",
    "StreamDecoder",
    "Batch",
    "SAMPLE_RECORD",
    "DecoderStats",
]

SPEC_LENGTHS = {
    0x01: 56, 0x02: 2, 0x03: 3, 0x04: 9, 0x10: 30, 0x11: 34, 0x12: 6, 0x13: 8,
    0x81: 0, 0x82: 2, 0x83: 0, 0x84: 0, 0x85: 0, 0x86: 6,
}  # fmt: skip


def test_architecture_names_are_exported() -> None:
    missing = [name for name in ARCHITECTURE_NAMES if not hasattr(firmware_protocol, name)]
    assert missing == []
    assert set(firmware_protocol.__all__) >= set(ARCHITECTURE_NAMES)
    assert (firmware_protocol.PROTOCOL_MAJOR, firmware_protocol.PROTOCOL_MINOR) == (1, 1)
    assert SYNC == 0xA5


def test_crc_parameters() -> None:
    assert crc16(b"123456789") == 0x29B1
    assert crc16(b"") == 0xFFFF
    assert binascii.crc_hqx(b"123456789", 0xFFFF) == 0x29B1


@given(st.integers(1, 20), st.integers(0, 70), st.data())
@DETERMINISTIC
def test_vectorised_crc_matches_scalar(count: int, width: int, data: st.DataObject) -> None:
    raw = data.draw(st.binary(min_size=count * width, max_size=count * width))
    matrix = np.frombuffer(raw, dtype=np.uint8).reshape(count, width)
    expected = [crc16(row.tobytes()) for row in matrix]
    assert crc16_rows(matrix).tolist() == expected


def test_payload_lengths_are_the_specification_table() -> None:
    assert {int(t): n for t, n in PAYLOAD_LENGTH.items()} == SPEC_LENGTHS
    assert {int(cls.TYPE) for cls in MESSAGE_CLASSES} == set(SPEC_LENGTHS)
    assert len(encode(Sample(0, (0,) * 6, 0), 0)) == 36
    assert max(SPEC_LENGTHS.values()) + 6 <= MAX_FRAME == 70
    assert all((t < 0x80) == (cls.__name__ not in {"Identify", "StartStream", "StopStream",
               "GetClock", "Ping", "ResendEvents"}) for t, cls in
               ((int(c.TYPE), c) for c in MESSAGE_CLASSES))  # fmt: skip


def test_flags_bit_positions() -> None:
    assert Flag.PROBE_CONTACT == 1 and Flag.BUTTON_1 == 2 and Flag.BUTTON_2 == 4
    assert [int(getattr(Flag, f"ENCODER_ERROR_{j}")) for j in range(1, 7)] == [
        1 << b for b in range(8, 14)
    ]
    assert Flag.SAMPLE_OVERRUN == 1 << 14 and Flag.REPLAY == 1 << 15


@pytest.mark.parametrize("cls", list(MESSAGE_STRATEGIES))
def test_round_trip_every_message_type(cls: type) -> None:
    @given(MESSAGE_STRATEGIES[cls], st.integers(0, 255))
    @DETERMINISTIC
    def check(message: object, seq: int) -> None:
        data = encode(message, seq)
        assert len(data) == PAYLOAD_LENGTH[message.TYPE] + 6
        assert data[0] == SYNC and data[1] == len(data) - 6 and data[2] == seq
        assert data[3] == message.TYPE
        assert int.from_bytes(data[-2:], "little") == crc16(data[1:-2])
        assert decode_frame(data) == Frame(seq, message)

    check()


def test_messages_are_frozen_and_slotted() -> None:
    sample = Sample(1, (1, 2, 3, 4, 5, 6), 0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        sample.time = 2  # type: ignore[misc]
    assert not hasattr(sample, "__dict__")
    assert [f.name for f in dataclasses.fields(IdentifyReply)] == [
        "protocol_major", "protocol_minor", "firmware", "max_rate_hz", "clock_hz", "boot_id",
        "serial", "counts_per_rev",
    ]  # fmt: skip


def test_identify_reply_layout_by_hand() -> None:
    reply = IdentifyReply(1, 0, (2, 3, 4), 1000, 1_000_000, 0xAABBCCDD, "SN1", (7,) * 6)
    payload = encode(reply, 9)[4:-2]
    assert payload[:6] == bytes([1, 0, 2, 3, 4, 0])
    assert payload[6:8] == (1000).to_bytes(2, "little")
    assert payload[8:12] == (1_000_000).to_bytes(4, "little")
    assert payload[12:16] == bytes.fromhex("ddccbbaa")
    assert payload[16:32] == b"SN1" + bytes(13)
    assert payload[32:] == (7).to_bytes(4, "little") * 6


@pytest.mark.parametrize(
    ("message", "seq", "text"),
    [
        (Sample(-1, (0,) * 6, 0), 0, "Sample.time = -1"),
        (Sample(0, (0,) * 5, 0), 0, "Sample.counts must have 6 values"),
        (Sample(0, (0, 0, 0, 0, 0, 2**32), 0), 0, "Sample.counts[5]"),
        (Sample(0, (0,) * 6, 1 << 16), 0, "u16"),
        (Sample(0.5, (0,) * 6, 0), 0, "must be an integer"),  # type: ignore[arg-type]
        (ProbeEvent(0, 0, None, 0), 0, "sequence of 6"),  # type: ignore[arg-type]
        (StartStream(70000), 0, "StartStream.rate_hz"),
        (Ack(256, 0), 0, "Ack.acked_seq"),
        (Ping(), 256, "seq = 256"),
        (IdentifyReply(1, 0, (1, 0, 0), 1, 1, 0, "x" * 17, (1,) * 6), 0, "printable ASCII"),
        (IdentifyReply(1, 0, (1, 0, 0), 1, 1, 0, "Größe", (1,) * 6), 0, "printable ASCII"),
        (IdentifyReply(1, 0, (1, 0, 0), 1, 1, 0, "a\0b", (1,) * 6), 0, "printable ASCII"),
        (IdentifyReply(1, 0, (1, 0, 0), 1, 1, 0, "ok", (1, 1, 1, 1, 1, 0)), 0, "range 1.."),
        (IdentifyReply(1, 0, (1, 0, 0), 1, 0, 0, "ok", (1,) * 6), 0, "clock_hz"),
        ("not a message", 0, "not a protocol message"),
    ],
)
def test_encoding_rejects_bad_fields(message: object, seq: int, text: str) -> None:
    with pytest.raises(EncodeError, match=text.replace("[", r"\[").replace("]", r"\]")):
        encode(message, seq)  # type: ignore[arg-type]
    assert issubclass(EncodeError, ValueError)


def test_encoding_accepts_numpy_integers_and_lists() -> None:
    counts = np.arange(6, dtype=np.uint32)
    frame = encode(Sample(np.uint32(5), list(counts), np.uint16(3)), np.uint8(1))  # type: ignore[arg-type]
    assert decode_frame(frame) == Frame(1, Sample(5, (0, 1, 2, 3, 4, 5), 3))


def test_decode_frame_rejects_everything_but_one_valid_frame() -> None:
    good = encode(Ping(), 3)
    for bad in (good[:-1], good + b"\0", b"\x00" + good[1:], good[:-1] + bytes([good[-1] ^ 1])):
        with pytest.raises(FrameError):
            decode_frame(bad)
    with pytest.raises(FrameError, match="unknown message type 0x7E"):
        decode_frame(frame_bytes(0x7E, 0, b""))
    with pytest.raises(FrameError, match="SAMPLE needs 30 payload bytes, got 29"):
        decode_payload(MessageType.SAMPLE, bytes(29))


def test_serial_decoding_stops_at_nul_and_never_raises() -> None:
    raw = encode(IdentifyReply(1, 0, (0, 0, 0), 1, 1, 0, "", (1,) * 6), 0)
    payload = bytearray(raw[4:-2])
    payload[16:32] = b"AB\xffC" + bytes(12)
    reply = decode_payload(MessageType.IDENTIFY_REPLY, bytes(payload))
    assert reply.serial == "AB\ufffdC"
    payload[16:32] = b"0123456789ABCDEF"
    assert decode_payload(MessageType.IDENTIFY_REPLY, bytes(payload)).serial == "0123456789ABCDEF"


@given(st.lists(MESSAGE_STRATEGIES[Sample], min_size=1, max_size=50), st.integers(0, 255))
@DETERMINISTIC
def test_bulk_encoder_matches_single_frames(samples: list[Sample], first: int) -> None:
    records = np.array(
        [((first + i) & 0xFF, s.time, s.counts, s.flags) for i, s in enumerate(samples)],
        dtype=SAMPLE_RECORD,
    )
    expected = b"".join(encode(s, (first + i) & 0xFF) for i, s in enumerate(samples))
    assert encode_samples(records) == expected


@given(messages)
@DETERMINISTIC
def test_message_type_ranges(message: object) -> None:
    assert 0x01 <= message.TYPE <= 0x7F or 0x80 <= message.TYPE <= 0xFF
    assert firmware_protocol.is_command(message.TYPE) == (message.TYPE >= 0x80)
