"""spec_device.c at the edges of SPEC.md: frames it must not answer, a refused start, the
overrun flag across streams, a link that does not drain, and the last event id of a boot.

Where a test must let the device reach a state while the host does not read, it waits for the
device's own announcement of that moment (``wait_note``); everything the host must have seen
is read up to the answer of a command sent after it, never for a length of time."""

from __future__ import annotations

from spec_device_rig import BareHost, answers, frame_of, is_answer, of_type

from firmware_protocol import (
    Ack,
    Flag,
    Frame,
    MessageType,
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

RATE_HZ = 200
WRAP = 1 << 32
TIMEOUT_S = 30.0
"""How long the host waits for an answer that must come: generous, a loaded machine is slow."""


def test_frames_of_device_types_are_never_answered(spec_device, bare_host) -> None:
    device = spec_device()
    host = bare_host(device)
    echoes = [
        encode(Sample(0, device.config.counts, 0), 9),  # catalogued, device -> host
        encode(Ack(4, MessageType.PING), 10),
        frame_of(11, 0x7F, b"\x01\x02\x03\x04\x05"),  # unassigned, device -> host half
        frame_of(12, 0x00, b""),  # reserved TYPE 0x00
    ]
    host.send_raw(b"".join(echoes))
    ping = host.send(Ping())
    frames = host.read_until(lambda fs: answers(fs, ping), TIMEOUT_S)
    assert [f.message for f in frames] == [Ack(ping, MessageType.PING)]  # section 9 rule 6
    stats = device.stop()
    assert stats["ignored"] == 4 and stats["unknown_types"] == 2


def test_a_refused_start_is_followed_by_the_status_that_says_why(spec_device, bare_host) -> None:
    device = spec_device(fault=7)
    host = bare_host(device)
    start = host.send(StartStream(RATE_HZ))
    frames = host.read_until(lambda fs: bool(of_type(fs, Status)), TIMEOUT_S)
    assert [f.message for f in frames] == [
        Nak(start, MessageType.START_STREAM, NakError.NOT_ALLOWED),
        Status(state=0, joint_error_mask=0, error_code=7, overruns=0),
    ]


FLOOD_HZ = 20_000
"""A SAMPLE rate that fills the pty's buffer (about 40 kB) within a few tens of ms."""


def test_a_stop_discards_the_pending_overrun_flag(spec_device, bare_host) -> None:
    device = spec_device(max_rate_hz=FLOOD_HZ)
    host = bare_host(device)
    host.command(StartStream(FLOOD_HZ))
    device.wait_note("overrun")  # not reading: the link blocks, the flag is pending
    host.command(StopStream(), timeout_s=TIMEOUT_S)  # what was queued comes before the ACK
    frames = host.command(StartStream(RATE_HZ), timeout_s=TIMEOUT_S)
    frames += host.read_until(lambda fs: bool(of_type(fs, Sample)), TIMEOUT_S)
    first = of_type(frames, Sample)[0].message
    assert not first.flags & Flag.SAMPLE_OVERRUN  # section 10, "Overrun flag across streams"
    assert device.stop()["overruns"] > 0


ATTEMPT_S = 1.0
"""A device that discards what does not fit may discard an answer: the host then asks again."""


def answered_ping(host: BareHost) -> list[Frame]:
    """PING until one is answered; every frame the device sent before that answer is read."""
    frames: list[Frame] = []
    for _ in range(int(TIMEOUT_S / ATTEMPT_S)):
        seq = host.send(Ping())
        frames += host.read_until(lambda fs, seq=seq: answers(fs, seq), ATTEMPT_S)
        if any(is_answer(f, seq) for f in frames):
            return frames
    raise AssertionError("no PING was answered")


def test_a_link_that_does_not_drain_loses_frames_but_not_seq_values(spec_device, bare_host) -> None:
    device = spec_device(max_rate_hz=FLOOD_HZ, probe_ms=2, probe_count=100, prio_room=16)
    host = bare_host(device)
    host.command(StartStream(FLOOD_HZ))
    device.wait_note("probes-done")  # the host holds the port but does not read
    host.send(StopStream())  # its ACK may be discarded too: the room is full
    frames = answered_ping(host)
    live = {f.message.event_id for f in of_type(frames, ProbeEvent)}
    missing = sorted(set(range(1, 101)) - live)
    assert len(live) >= 16 and missing, "the device holds its room's worth, then discards"
    replayed: set[int] = set()
    for _ in range(20):  # this device discards replays beyond its room too (a SHOULD, 10)
        lacking = sorted(set(missing) - replayed)
        if not lacking:
            break
        replay = host.command(ResendEvents(lacking[0], 65535), timeout_s=ATTEMPT_S)
        replayed |= {f.message.event_id for f in of_type(replay, ProbeEvent)}
    assert set(missing) <= replayed
    answered_ping(host)  # every frame sent before its ACK is counted
    stats = device.stop()
    assert stats["tx_lost"] > 0 and stats["events"] == 100
    assert host.decoder.stats.sequence_gaps % 256 == stats["tx_lost"] % 256  # section 5


def test_the_last_event_id_of_a_boot_is_never_exceeded(spec_device, bare_host) -> None:
    last = WRAP - 1
    device = spec_device(probe_ms=5, events_issued=last - 3)
    host = bare_host(device)
    frames = host.command(StartStream(RATE_HZ))
    frames += host.read_until(lambda fs: len(of_type(fs, ProbeEvent)) >= 3, TIMEOUT_S)
    assert [f.message.event_id for f in of_type(frames, ProbeEvent)] == [last - 2, last - 1, last]
    replay = host.command(ResendEvents(last - 5, 65535))  # last-5 and last-4 left with no ring
    assert [f.message.event_id for f in of_type(replay, ProbeEvent)] == [last - 2, last - 1, last]
    assert replay[-1].message == Nak(
        replay[-1].message.acked_seq, MessageType.RESEND_EVENTS, NakError.EVENT_GONE
    )
    assert device.stop()["events"] == last  # section 11.2: ids never wrap
