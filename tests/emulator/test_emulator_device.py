"""DeviceEngine: every host command, exact samples, events, overruns and STATUS (no I/O)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import pytest

from aacmm_daemon.emulator import EmulatedArm
from aacmm_daemon.emulator.device import IDLE_EXPIRY_S
from firmware_protocol import (
    Ack,
    ButtonEvent,
    Clock,
    Flag,
    GetClock,
    Identify,
    IdentifyReply,
    Nak,
    NakError,
    Ping,
    ProbeEvent,
    ResendEvents,
    Sample,
    StartStream,
    Status,
    StopStream,
    encode,
)
from firmware_protocol.codec import frame_bytes

if TYPE_CHECKING:
    from conftest import EngineHost, FakeClock

POSE = [10.0, -20.0, 30.0, -40.0, 50.0, -60.0]
CPR = 1 << 24
EXACT = [round(q / 360 * CPR) % CPR for q in POSE]


@pytest.fixture
def arm(clock: FakeClock) -> EmulatedArm:
    arm = EmulatedArm(time_source=clock, seed=4, boot_id=0xB007, serial="SN-1234")
    arm.set_pose(POSE)
    return arm


@pytest.fixture
def host(arm: EmulatedArm, engine_host: Callable[[EmulatedArm], EngineHost]) -> EngineHost:
    return engine_host(arm)


def _streaming(host: EngineHost, rate: int = 1000) -> None:
    host.send(StartStream(rate))


def test_identify_replies_then_acks(host: EngineHost) -> None:
    frames = host.send(Identify())
    reply, ack = (f.message for f in frames)
    assert reply == IdentifyReply(1, 1, (1, 0, 0), 1000, 1_000_000, 0xB007, "SN-1234", (CPR,) * 6)
    assert ack == Ack(0, 0x81)
    assert [f.seq for f in frames] == [0, 1]


def test_protocol_version_override_is_reported(clock: FakeClock, engine_host: Callable) -> None:
    arm = EmulatedArm(time_source=clock, protocol_version=(2, 3))
    reply = engine_host(arm).send(Identify())[0].message
    assert (reply.protocol_major, reply.protocol_minor) == (2, 3)


@pytest.mark.parametrize("rate", [0, 1001])
def test_start_stream_refuses_a_bad_rate(host: EngineHost, rate: int) -> None:
    (frame,) = host.send(StartStream(rate))
    assert frame.message == Nak(0, 0x82, NakError.BAD_ARGUMENT)
    assert host.poll() == []


def test_start_stream_acks_then_reports_streaming(host: EngineHost) -> None:
    ack, status = (f.message for f in host.send(StartStream(500)))
    assert ack == Ack(0, 0x82)
    assert status == Status(1, 0, 0, 0)
    assert host.engine.rate_hz == 500


def test_get_clock_sends_clock_then_ack(host: EngineHost, clock: FakeClock) -> None:
    clock.advance(12.345678)
    host.send(Ping())
    clock_msg, ack = (f.message for f in host.send(GetClock()))
    assert clock_msg == Clock(1, 12_345_678)
    assert ack == Ack(1, 0x84)


def test_ping_and_stop_when_idle_are_acked(host: EngineHost) -> None:
    assert [f.message for f in host.send(Ping())] == [Ack(0, 0x85)]
    assert [f.message for f in host.send(StopStream())] == [Ack(1, 0x83)]


@pytest.mark.parametrize(
    ("kind", "frame"),
    [
        (0x99, frame_bytes(0x99, 7, b"\x01\x02\x03")),
        (0xFF, frame_bytes(0xFF, 7, b"")),
        (0x80, frame_bytes(0x80, 7, bytes(64))),
    ],
)
def test_unknown_commands_get_nak_1(host: EngineHost, kind: int, frame: bytes) -> None:
    (answer,) = host.send_raw(frame)
    assert answer.message == Nak(7, kind, NakError.UNKNOWN_COMMAND)


@pytest.mark.parametrize(
    "frame",
    [
        encode(Sample(0, (0,) * 6, 0), 7),
        encode(Ack(3, 0x85), 7),
        encode(Nak(3, 0x85, NakError.UNKNOWN_COMMAND), 7),
        frame_bytes(0x7F, 7, b"\x01"),
        frame_bytes(0x00, 7, bytes(64)),
    ],
)
def test_device_direction_frames_are_ignored(host: EngineHost, frame: bytes) -> None:
    assert host.send_raw(frame) == []
    assert host.engine.stats.ignored == 1 and host.engine.stats.naks == 0
    assert [f.message for f in host.send_raw(encode(Ping(), 8))] == [Ack(8, 0x85)]


def test_a_link_that_echoes_does_not_make_the_device_answer_itself(host: EngineHost) -> None:
    out = host.engine.receive(frame_bytes(0x99, 1, b"") + encode(Identify(), 2))
    for _ in range(3):  # the loop-back plug: everything the device says comes back to it
        out = host.engine.receive(b"".join(out))
    assert out == [] and host.engine.stats.ignored == 3


def test_bad_crc_is_ignored_and_the_next_command_answered(host: EngineHost) -> None:
    bad = bytearray(encode(Ping(), 3))
    bad[-1] ^= 0x40
    assert host.send_raw(bytes(bad)) == []
    assert host.engine.decoder_stats.crc_errors == 1
    assert [f.message for f in host.send_raw(encode(Ping(), 4))] == [Ack(4, 0x85)]


def test_known_command_with_wrong_length_is_ignored(host: EngineHost) -> None:
    assert host.send_raw(frame_bytes(0x85, 1, b"\x00")) == []


def test_idle_rule_frees_a_command_stuck_behind_a_corrupted_length(
    host: EngineHost, clock: FakeClock
) -> None:
    assert host.send_raw(b"\xa5\x30" + encode(Ping(), 9)) == []
    clock.advance(IDLE_EXPIRY_S / 2)
    assert host.poll() == []
    clock.advance(IDLE_EXPIRY_S)
    assert [f.message for f in host.poll()] == [Ack(9, 0x85)]


def test_held_pose_samples_are_exact(host: EngineHost, clock: FakeClock) -> None:
    clock.advance(0.5)
    _streaming(host)
    start = host.engine.arm.device_ticks(clock.t)
    samples: list[Sample] = []
    for _ in range(20):
        clock.advance(0.0137)
        samples += [f.message for f in host.poll() if isinstance(f.message, Sample)]
    assert len(samples) == (host.engine.arm.device_ticks(clock.t) - start) // 1000 + 1 > 270
    assert [s.time for s in samples] == [start + 1000 * k for k in range(len(samples))]
    assert all(list(s.counts) == EXACT and s.flags == 0 for s in samples)
    assert host.decoder.stats.sequence_gaps == 0


def test_non_integer_periods_stamp_the_exact_tick(host: EngineHost, clock: FakeClock) -> None:
    _streaming(host, rate=300)
    start = host.engine.arm.device_ticks(clock.t)
    clock.advance(1.0)
    times = [f.message.time for f in host.poll() if isinstance(f.message, Sample)]
    assert times == [start + k * 1_000_000 // 300 for k in range(301)]


def test_time_field_wraps_at_32_bits(clock: FakeClock, engine_host: Callable) -> None:
    arm = EmulatedArm(time_source=clock, clock_offset_ticks=2**32 - 2500)
    host = engine_host(arm)
    _streaming(host)
    clock.advance(0.0050001)
    times = [f.message.time for f in host.poll() if isinstance(f.message, Sample)]
    assert times == [(2**32 - 2500 + 1000 * k) % 2**32 for k in range(6)]


def test_same_rate_start_keeps_the_schedule(host: EngineHost, clock: FakeClock) -> None:
    _streaming(host)
    clock.advance(0.0025)
    first = [f.message.time for f in host.poll() if isinstance(f.message, Sample)]
    clock.advance(0.0004)
    host.send(StartStream(1000))
    clock.advance(0.002)
    later = [f.message.time for f in host.poll() if isinstance(f.message, Sample)]
    assert first + later == [1000 * k for k in range(5)]


def test_stop_stream_stops_samples_and_reports_idle(host: EngineHost, clock: FakeClock) -> None:
    _streaming(host)
    clock.advance(0.01)
    host.poll()
    ack, status = (f.message for f in host.send(StopStream()))
    assert isinstance(ack, Ack) and status == Status(0, 0, 0, 0)
    clock.advance(0.5)
    assert host.poll() == []


def test_status_every_second_while_streaming(host: EngineHost, clock: FakeClock) -> None:
    _streaming(host)
    statuses = 0
    for _ in range(350):
        clock.advance(0.01)
        statuses += sum(isinstance(f.message, Status) for f in host.poll())
    assert statuses == 3


def test_full_transmit_buffer_skips_samples_without_seq_gaps(
    host: EngineHost, clock: FakeClock
) -> None:
    _streaming(host)
    clock.advance(0.0095)
    kept = [f.message for f in host.poll(budget=36 * 4)]
    assert [s.time for s in kept] == [6000, 7000, 8000, 9000]
    assert kept[0].flags == Flag.SAMPLE_OVERRUN and kept[1].flags == 0
    assert host.engine.stats.overruns == 6
    clock.advance(1.0)
    statuses = [f.message for f in host.poll() if isinstance(f.message, Status)]
    assert statuses[-1].overruns == 6
    assert host.decoder.stats.sequence_gaps == 0


def test_probe_event_latched_between_samples_keeps_time_order(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    arm.follow_trajectory(1)
    _streaming(host)
    clock.advance(0.0025)
    trigger_instant = clock.t
    event_id = arm.trigger()
    clock.advance(0.002)
    frames = [f.message for f in host.poll()]
    assert [type(m).__name__ for m in frames] == ["Sample"] * 3 + ["ProbeEvent"] + ["Sample"] * 2
    event = frames[3]
    assert event.event_id == event_id and event.time == arm.device_ticks(trigger_instant) == 2500
    assert list(event.counts) == arm.counts_for(arm.q_deg_at(trigger_instant)).tolist()
    assert event.counts not in (frames[2].counts, frames[4].counts)


def test_probe_event_fields_and_events_when_idle(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    arm.press(2)
    event_id = arm.trigger()
    button, probe = (f.message for f in host.poll())
    assert button == ButtonEvent(0, 2, 2)
    assert probe == ProbeEvent(event_id, 0, tuple(EXACT), Flag.PROBE_CONTACT | Flag.BUTTON_2)


def test_resend_events_replays_held_events_then_acks(host: EngineHost, arm: EmulatedArm) -> None:
    ids = [arm.trigger() for _ in range(3)]
    live = [f.message for f in host.poll()]
    frames = host.send(ResendEvents(1, 255))
    replays, ack = [f.message for f in frames[:-1]], frames[-1].message
    assert [e.event_id for e in replays] == ids
    assert all(e.flags == live[i].flags | Flag.REPLAY for i, e in enumerate(replays))
    assert [(e.time, e.counts) for e in replays] == [(e.time, e.counts) for e in live]
    assert ack == Ack(0, 0x86)
    assert [f.message for f in host.send(ResendEvents(4, 100))] == [Ack(1, 0x86)]
    assert [f.message for f in host.send(ResendEvents(1, 0))] == [Ack(2, 0x86)]


def test_resend_of_an_overwritten_event_naks_event_gone(
    clock: FakeClock, engine_host: Callable
) -> None:
    arm = EmulatedArm(time_source=clock, event_ring_size=2)
    host = engine_host(arm)
    for _ in range(5):
        arm.trigger()
    host.poll()
    frames = host.send(ResendEvents(3, 3))
    assert [f.message.event_id for f in frames[:-1]] == [4, 5]
    assert frames[-1].message == Nak(0, 0x86, NakError.EVENT_GONE)


def test_encoder_error_flags_samples_and_status_on_change(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    _streaming(host)
    clock.advance(0.0005)
    host.poll()
    arm.set_encoder_error(3)
    clock.advance(0.001)
    frames = [f.message for f in host.poll()]
    assert frames[0] == Status(1, 0b100, 0, 0)
    assert frames[1].flags == Flag.ENCODER_ERROR_3


def test_firmware_fault_stops_streaming_and_refuses_start(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    _streaming(host)
    arm.set_error_code(0x0102)
    clock.advance(0.01)
    assert [f.message for f in host.poll()] == [Status(0, 0, 0x0102, 0)]
    refused = [f.message for f in host.send(StartStream(100))]
    assert refused == [Nak(1, 0x82, NakError.NOT_ALLOWED), Status(0, 0, 0x0102, 0)]
    arm.set_error_code(0)
    assert [f.message for f in host.poll()] == [Status(0, 0, 0, 0)]
    assert isinstance(host.send(StartStream(100))[0].message, Ack)


def test_reset_link_stops_streaming_but_keeps_seq_and_events(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    _streaming(host)
    clock.advance(0.003)
    host.poll()
    arm.trigger()
    host.engine.reset_link()
    clock.advance(0.01)
    (event,) = [f.message for f in host.poll()]
    assert isinstance(event, ProbeEvent) and event.event_id == 1
    assert not host.engine.streaming
    assert host.decoder.stats.sequence_gaps == 0


def test_samples_are_the_encoders_of_a_moving_arm(
    host: EngineHost, clock: FakeClock, arm: EmulatedArm
) -> None:
    arm.follow_trajectory(9)
    _streaming(host, rate=250)
    clock.advance(2.0)
    host.poll()
    clock.advance(0.1)
    samples = [f.message for f in host.poll() if isinstance(f.message, Sample)]
    ticks = np.array([s.time for s in samples])
    expected = arm.counts_for(arm.motion.at_many(arm.clock.host_times(ticks)))
    assert np.array_equal(np.array([s.counts for s in samples]), expected)
