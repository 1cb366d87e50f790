"""Regenerate the golden vectors: python firmware_protocol/vectors/generate.py

The JSON files are the committed contract; this script only documents how they were made.
Regenerate only for a deliberate protocol change, then review the diff by hand.
"""

from __future__ import annotations

import dataclasses
import json
import random
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent.parent))

from firmware_protocol import (  # noqa: E402
    PROTOCOL_MAJOR,
    PROTOCOL_MINOR,
    Ack,
    ButtonEvent,
    Clock,
    Flag,
    Frame,
    GetClock,
    Identify,
    IdentifyReply,
    Message,
    Nak,
    Ping,
    ProbeEvent,
    ResendEvents,
    Sample,
    SetTemperatureReports,
    StartStream,
    Status,
    StopStream,
    StreamDecoder,
    Temperature,
    crc16,
    encode,
)
from firmware_protocol.codec import frame_bytes  # noqa: E402

COUNTS = (0, 1, 0x00A5A5A5, 8_388_608, 16_777_215, 0xFFFFFFFE)

MESSAGES: list[tuple[str, int, Message]] = [
    (
        "identify_reply",
        0,
        IdentifyReply(1, 0, (2, 3, 4), 2000, 1_000_000, 0x1234ABCD, "AACMM-00042", (1 << 24,) * 6),
    ),
    (
        "identify_reply_full_serial",
        255,
        IdentifyReply(
            1, 7, (255, 0, 9), 65535, 0xFFFFFFFF, 0, "ABCDEFGHIJKLMNOP", (1, 2, 3, 4, 5, 6)
        ),
    ),
    ("ack", 1, Ack(0x10, 0x82)),
    ("nak_unknown_command", 2, Nak(0x11, 0x99, 1)),
    ("nak_event_gone", 3, Nak(0xFF, 0x86, 4)),
    ("clock", 4, Clock(0x12, 0x0123456789ABCDEF)),
    ("sample", 5, Sample(1_000_000, (100, 200, 300, 400, 500, 600), 0)),
    ("sample_all_flags", 6, Sample(0xFFFFFFFF, COUNTS, 0x7F07)),
    (
        "probe_event",
        7,
        ProbeEvent(1, 123_456, (8_388_608, 1, 2, 3, 4, 5), Flag.PROBE_CONTACT | Flag.BUTTON_1),
    ),
    (
        "probe_event_replay",
        8,
        ProbeEvent(0xFFFFFFFE, 0xA5A5A5A5, COUNTS, Flag.PROBE_CONTACT | Flag.REPLAY),
    ),
    ("button_event", 9, ButtonEvent(42, 0b01, 0b01)),
    ("status", 10, Status(1, 0b100001, 0x0102, 7)),
    (
        "temperature",
        11,
        Temperature(0x00C0FFEE, 7, 0b1011111, (2012, 2150, -550, 2399, 0, 3276, 2000, *(0,) * 9)),
    ),
    ("temperature_extremes", 12, Temperature(0, 16, 0xFFFF, (-32768, 32767, *(2000,) * 14))),
    ("identify", 0, Identify()),
    ("start_stream", 1, StartStream(1000)),
    ("stop_stream", 2, StopStream()),
    ("get_clock", 3, GetClock()),
    ("ping", 4, Ping()),
    ("resend_events", 5, ResendEvents(17, 65535)),
    ("set_temperature_reports", 6, SetTemperatureReports(1000)),
]


def fields_json(message: Message) -> dict[str, Any]:
    return {
        f.name: list(v) if isinstance(v := getattr(message, f.name), tuple) else v
        for f in dataclasses.fields(message)
    }


def frame_json(frame: Frame) -> dict[str, Any]:
    message = frame.message
    return {"seq": frame.seq, "type": message.TYPE.name, "fields": fields_json(message)}


def samples(first_seq: int, count: int, time0: int = 5_000) -> list[bytes]:
    return [
        encode(Sample(time0 + 1000 * i, (i, 0xA5, 0xA5A5, 7, 8, 9), 0), (first_seq + i) & 0xFF)
        for i in range(count)
    ]


def flip(frame: bytes, index: int, bit: int) -> bytes:
    data = bytearray(frame)
    data[index] ^= 1 << bit
    return bytes(data)


def stream_cases() -> list[tuple[str, str, bytes, bool]]:
    rng = random.Random(20240603)
    s = samples(0, 6)
    mixed = [
        encode(Status(1, 0, 0, 0), 0),
        *samples(1, 2),
        encode(ProbeEvent(5, 6000, (1, 2, 3, 4, 5, 6), 1), 3),
        encode(ButtonEvent(6100, 2, 2), 4),
        encode(Ack(9, 0x82), 5),
    ]
    garbage = bytes(rng.getrandbits(8) for _ in range(40)) + b"\xa5\x40\x00"
    wrong_len = frame_bytes(0x10, 2, bytes(29))
    unknown = frame_bytes(0x7E, 2, b"future")
    corrupt_len_ping = b"\xa5\x3c\x07\x85" + encode(Ping(), 7)[4:]
    return [
        ("clean_mixed", "every device message kind back to back", b"".join(mixed), False),
        (
            "garbage_between_frames",
            "random bytes (and a stale SYNC with LEN 64) between frames",
            s[0] + garbage + s[1] + b"\xa5\xa5\xff\x00" + s[2],
            False,
        ),
        (
            "bit_flip_payload",
            "one bit flipped in the 2nd frame's payload",
            s[0] + flip(s[1], 9, 3) + s[2],
            False,
        ),
        (
            "bit_flip_len",
            "LEN of the 2nd frame corrupted",
            s[0] + flip(s[1], 1, 6) + s[2] + s[3],
            False,
        ),
        ("bit_flip_sync", "SYNC of the 2nd frame corrupted", s[0] + flip(s[1], 0, 0) + s[2], False),
        ("bit_flip_crc", "CRC of the 2nd frame corrupted", s[0] + flip(s[1], 35, 7) + s[2], False),
        (
            "dropped_byte",
            "one byte lost inside the 2nd frame",
            s[0] + s[1][:20] + s[1][21:] + s[2] + s[3],
            False,
        ),
        (
            "truncated_end",
            "the last frame is cut short: held back, not delivered",
            s[0] + s[1] + s[2][:30],
            False,
        ),
        (
            "truncated_end_expired",
            "as truncated_end, then the idle rule fires",
            s[0] + s[1] + s[2][:30],
            True,
        ),
        ("bad_len_over_64", "a SYNC followed by LEN > 64", s[0] + b"\xa5\x41" + s[1], False),
        (
            "bad_len_valid_crc",
            "a CRC-valid SAMPLE with LEN 29: length error, skipped whole",
            s[0] + wrong_len + s[3],
            False,
        ),
        (
            "unknown_type",
            "a CRC-valid frame of unknown TYPE 0x7E: skipped whole, no gap",
            s[0] + s[1] + unknown + s[3],
            False,
        ),
        (
            "sequence_gap_wrap",
            "SEQ 250, 251, then 3: 7 frames missing across the wrap",
            b"".join(samples(250, 2)) + samples(3, 1)[0],
            False,
        ),
        (
            "stalled_command_then_retry",
            "a command whose LEN was corrupted to 60, then its retry; only the idle rule frees it",
            corrupt_len_ping + encode(Ping(), 8),
            True,
        ),
        (
            "bit_flip_every_frame_type",
            "a flip in every other frame",
            b"".join(flip(f, 5, 1) if i % 2 else f for i, f in enumerate(mixed)),
            False,
        ),
    ]


def decode_stream(data: bytes, expire: bool) -> dict[str, Any]:
    decoder = StreamDecoder()
    frames = decoder.feed(data)
    if expire:
        frames += decoder.expire()
    return {
        "frames": [frame_json(f) for f in frames],
        "stats": dataclasses.asdict(decoder.stats),
        "pending": decoder.pending,
    }


def main() -> None:
    messages = [
        {
            "name": name,
            "type": message.TYPE.name,
            "type_code": int(message.TYPE),
            "seq": seq,
            "fields": fields_json(message),
            "hex": encode(message, seq).hex(),
        }
        for name, seq, message in MESSAGES
    ]
    header = {
        "protocol": f"{PROTOCOL_MAJOR}.{PROTOCOL_MINOR}",
        "crc": {"input_ascii": "123456789", "check": crc16(b"123456789")},
    }
    streams = [
        {"name": name, "description": text, "hex": data.hex(), "expire": expire}
        | decode_stream(data, expire)
        for name, text, data, expire in stream_cases()
    ]
    for filename, body in (
        ("messages.json", {"messages": messages}),
        ("streams.json", {"streams": streams}),
    ):
        text = json.dumps(header | body, indent=1) + "\n"
        (HERE / filename).write_text(text, encoding="utf-8")


if __name__ == "__main__":
    main()
