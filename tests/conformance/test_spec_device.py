"""A device written from SPEC.md alone (spec_device.c) against the project's host side.

Part 1 speaks to it with nothing but pyserial and `firmware_protocol.StreamDecoder`, checking
every answer against the rule of SPEC.md it follows. Part 2 runs the daemon's driver
(`ArmLink` + `PointPipeline`) against it: if these pass, firmware from another company that
follows the text will work with the daemon.
"""

from __future__ import annotations

import numpy as np
from spec_device_rig import (
    POSE_DEG,
    BareHost,
    Collector,
    DeviceConfig,
    answers,
    counts_for,
    frame_of,
    is_answer,
    of_type,
    q_deg_of,
    start_link,
    wait_for,
)

from aacmm_daemon.driver import LinkTiming, Reconnect
from aacmm_daemon.kinematics import ParameterSet, probe_points
from firmware_protocol import (
    Ack,
    Clock,
    Flag,
    Frame,
    GetClock,
    Identify,
    IdentifyReply,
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
TIMEOUT_S = 30.0
"""How long a host waits for what must come: generous, a loaded machine is only slower."""
WRAP = 1 << 32


def assert_clean(host: BareHost) -> None:
    """SPEC.md section 6 counters: a conforming device on a clean link produces no errors."""
    stats = host.decoder.stats
    assert (stats.crc_errors, stats.length_errors, stats.unknown_types) == (0, 0, 0)
    assert (stats.bytes_discarded, stats.sequence_gaps) == (0, 0)


def assert_periodic(times: np.ndarray, flags: np.ndarray, period: float, wrap: int = 0) -> None:
    """SPEC.md section 10: one SAMPLE per period; a missing one shows as SAMPLE_OVERRUN.

    Under CPU load the device may drop SAMPLEs, so gaps of whole periods are allowed, but
    only on frames that say so; a silent gap would be a lost frame.
    """
    steps = np.diff(times) % wrap if wrap else np.diff(times)
    assert steps.size and (steps % period == 0).all() and (steps > 0).all(), set(steps)
    overrun = (np.asarray(flags[1:]) & Flag.SAMPLE_OVERRUN) != 0
    assert ((steps > period) == overrun).all()
    assert (np.asarray(flags) & ~Flag.SAMPLE_OVERRUN == 0).all()


def assert_sample_stream(frames: list[Frame], period: int) -> None:
    samples = [f.message for f in of_type(frames, Sample)]
    times = np.array([s.time for s in samples], dtype=np.int64)
    assert_periodic(times, np.array([s.flags for s in samples]), period, WRAP)


# -- part 1: the bare host -------------------------------------------------------------------


def test_identify_reply_carries_the_configuration_and_directly_precedes_its_ack(
    spec_device, bare_host
) -> None:
    device = spec_device()
    host = bare_host(device)
    seq = host.send(Identify())
    frames = host.read_until(lambda fs: answers(fs, seq), TIMEOUT_S)

    cfg = device.config
    assert [f.seq for f in frames] == [0, 1]  # section 5: the device's first frame has SEQ 0
    assert frames[0].message == IdentifyReply(
        protocol_major=1,
        protocol_minor=0,
        firmware=cfg.firmware,
        max_rate_hz=cfg.max_rate_hz,
        clock_hz=cfg.clock_hz,
        boot_id=cfg.boot_id,
        serial=cfg.serial,
        counts_per_rev=cfg.counts_per_rev,
    )
    assert frames[1].message == Ack(seq, MessageType.IDENTIFY)
    assert_clean(host)


def test_a_stream_holds_the_pose_at_the_commanded_period_and_stops_after_the_ack(
    spec_device, bare_host
) -> None:
    device = spec_device()
    host = bare_host(device)
    start = host.command(StartStream(RATE_HZ))
    assert start[-1].message == Ack(start[-1].message.acked_seq, MessageType.START_STREAM)
    streamed = host.read_until(lambda fs: len(of_type(fs, Sample)) >= 40, TIMEOUT_S)
    stop_seq = host.send(StopStream())
    tail = host.read_until(lambda fs: any(is_answer(f, stop_seq) for f in fs), TIMEOUT_S)
    tail += host.command(Ping(), TIMEOUT_S)  # whatever followed the ACK is in by its answer

    cfg = device.config
    samples = of_type(start + streamed, Sample)
    assert len(samples) >= 40
    assert {s.message.counts for s in samples} == {cfg.counts}
    assert_sample_stream(samples, round(cfg.clock_hz / RATE_HZ))
    statuses = [f.message for f in of_type(start + streamed, Status)]
    assert statuses[0] == Status(state=1, joint_error_mask=0, error_code=0, overruns=0)

    ack_at = next(i for i, f in enumerate(tail) if is_answer(f, stop_seq))
    assert tail[ack_at].message == Ack(stop_seq, MessageType.STOP_STREAM)
    assert not of_type(tail[ack_at:], Sample)  # section 7 STOP_STREAM
    assert [f.message.state for f in of_type(tail[ack_at:], Status)] == [0]
    assert_clean(host)
    assert device.stop()["crc_errors"] == 0


def test_a_pose_given_in_degrees_streams_the_matching_counts(spec_device, bare_host) -> None:
    device = spec_device(pose_deg=POSE_DEG)
    host = bare_host(device)
    host.command(StartStream(RATE_HZ))
    sample = of_type(host.read_until(lambda fs: bool(of_type(fs, Sample)), TIMEOUT_S), Sample)[0]
    assert sample.message.counts == counts_for(POSE_DEG, device.config.counts_per_rev)
    half_count_deg = 180.0 / np.asarray(device.config.counts_per_rev)
    error = np.abs(q_deg_of(sample.message.counts, device.config.counts_per_rev) - POSE_DEG)
    assert (error <= half_count_deg).all()


def test_clock_replies_come_immediately_before_their_ack_and_count_device_ticks(
    spec_device, bare_host
) -> None:
    device = spec_device(uptime_s=100.0)
    host = bare_host(device)
    host.command(StartStream(RATE_HZ))
    clocks: list[int] = []
    for _ in range(3):
        frames = host.command(GetClock())
        seq = frames[-1].message.acked_seq
        clock, ack = frames[-2], frames[-1]
        assert isinstance(clock.message, Clock) and clock.message.acked_seq == seq
        assert ack.message == Ack(seq, MessageType.GET_CLOCK) and ack.seq == clock.seq + 1
        last_sample = of_type(frames, Sample)[-1].message.time if of_type(frames, Sample) else None
        if last_sample is not None:  # the CLOCK latch is later than any sample already sent
            assert 0 < (clock.message.clock - last_sample) % WRAP < WRAP // 2
        clocks.append(clock.message.clock)
    assert clocks == sorted(clocks)
    assert clocks[0] >= 100 * device.config.clock_hz  # ticks since power-up, 64 bits
    assert_clean(host)


def test_commands_are_refused_with_the_nak_codes_of_the_spec(spec_device, bare_host) -> None:
    device = spec_device()
    host = bare_host(device)
    for rate in (0, device.config.max_rate_hz + 1):
        answer = host.command(StartStream(rate))[-1].message
        assert answer == Nak(answer.acked_seq, MessageType.START_STREAM, NakError.BAD_ARGUMENT)

    unknown_seq = host.seq
    host.send_raw(frame_of(unknown_seq, 0x99, b"\x01\x02"))  # section 9 rule 6, any LEN
    host.seq += 1
    answer = host.read_until(lambda fs: answers(fs, unknown_seq), TIMEOUT_S)[-1].message
    assert answer == Nak(unknown_seq, 0x99, NakError.UNKNOWN_COMMAND)

    wrong_len = host.seq
    host.send_raw(frame_of(wrong_len, MessageType.PING, b"\x00"))  # catalogued, LEN 1 != 0
    host.seq += 1
    ping = host.send(Ping())
    frames = host.read_until(lambda fs: answers(fs, ping), TIMEOUT_S)
    assert [f.message for f in frames] == [Ack(ping, MessageType.PING)]  # no answer to LEN 1

    faulty = spec_device(fault=7)
    faulty_host = bare_host(faulty)
    answer = faulty_host.command(StartStream(RATE_HZ))[-1].message
    assert answer == Nak(answer.acked_seq, MessageType.START_STREAM, NakError.NOT_ALLOWED)
    assert_clean(host)
    assert_clean(faulty_host)


def test_repeated_commands_are_idempotent(spec_device, bare_host) -> None:
    device = spec_device()
    host = bare_host(device)
    frames = host.command(StartStream(RATE_HZ))
    frames += host.read_until(lambda fs: bool(of_type(fs, Status)) and len(fs) > 5, TIMEOUT_S)
    frames += host.command(StartStream(RATE_HZ))
    frames += host.read_until(lambda fs: len(of_type(fs, Sample)) >= 5, TIMEOUT_S)
    frames += host.command(Ping(), TIMEOUT_S)
    assert [f.message.acked_type for f in of_type(frames, Ack)] == [
        MessageType.START_STREAM
    ] * 2 + [MessageType.PING]
    assert [f.message.state for f in of_type(frames, Status)] == [1]  # one state change only
    assert_sample_stream(frames, round(device.config.clock_hz / RATE_HZ))  # period not restarted
    for _ in range(2):
        host.command(StopStream())
    assert [f.message for f in host.command(Ping())][-1] == Ack(host.seq - 1, MessageType.PING)
    assert_clean(host)


def test_probe_events_are_latched_numbered_from_one_and_replayed_on_request(
    spec_device, bare_host
) -> None:
    device = spec_device(probe_ms=4, probe_count=40, ring=32)
    host = bare_host(device)
    frames = host.command(StartStream(RATE_HZ))
    frames += host.read_until(lambda fs: len(of_type(fs, ProbeEvent)) >= 40, TIMEOUT_S)
    host.command(StopStream())
    live = {f.message.event_id: f.message for f in of_type(frames, ProbeEvent)}
    assert sorted(live) == list(range(1, 41))
    assert {e.counts for e in live.values()} == {device.config.counts}
    assert {e.flags for e in live.values()} == {Flag.PROBE_CONTACT}
    tick = round(device.config.clock_hz * 4 / 1000)
    assert {(live[i + 1].time - live[i].time) % WRAP for i in range(1, 40)} == {tick}

    def replay(first: int, count: int) -> tuple[list[ProbeEvent], Ack | Nak]:
        got = host.command(ResendEvents(first, count))
        return [f.message for f in of_type(got, ProbeEvent)], got[-1].message

    def replayed(event: ProbeEvent) -> ProbeEvent:
        return ProbeEvent(event.event_id, event.time, event.counts, event.flags | Flag.REPLAY)

    events, answer = replay(1, 255)  # ids 1..8 fell out of the 32-event ring
    assert events == [replayed(live[i]) for i in range(9, 41)]
    assert isinstance(answer, Nak) and answer.error == NakError.EVENT_GONE
    events, answer = replay(20, 5)
    assert events == [replayed(live[i]) for i in range(20, 25)] and isinstance(answer, Ack)
    for first, count in ((41, 255), (30, 0), (0, 1), (WRAP - 1, 255)):
        events, answer = replay(first, count)  # ids not issued: neither sent nor an error
        assert events == [] and isinstance(answer, Ack)
    assert_clean(host)


def test_the_device_decoder_recovers_from_garbage_corruption_and_a_stalled_frame(
    spec_device, bare_host
) -> None:
    device = spec_device()
    host = bare_host(device)
    corrupted = bytearray(encode(Ping(), host.seq))
    corrupted[3] ^= 0x04
    host.seq += 1
    host.send_raw(b"\x00\xa5\xff\x13" + bytes(corrupted))
    host.send_raw(encode(Ping(), host.seq)[:3])  # LEN 0 frame cut after SEQ: the idle rule frees it
    host.seq += 1
    device.wait_note("expired")
    ping = host.send(Ping())
    assert [f.message for f in host.read_until(lambda fs: answers(fs, ping), TIMEOUT_S)] == [
        Ack(ping, MessageType.PING)
    ]
    stats = device.stop()
    assert stats["crc_errors"] >= 1 and stats["expired"] >= 1
    assert stats["rx_frames"] == 1


# -- part 2: the daemon's driver -------------------------------------------------------------


def check_points(config: DeviceConfig, collector: Collector) -> None:
    counts = collector.column("counts")
    assert (counts == np.asarray(config.counts)).all()
    np.testing.assert_allclose(collector.column("q_deg"), np.tile(config.q_deg, (len(counts), 1)))
    expected_xyz = probe_points(ParameterSet.nominal(), config.q_deg[None, :])[0]
    np.testing.assert_allclose(collector.column("xyz_mm"), np.tile(expected_xyz, (len(counts), 1)))


def test_the_driver_streams_the_held_pose_in_device_time(spec_device) -> None:
    device = spec_device()
    collector = Collector()
    link = start_link(device, collector, LinkTiming(RATE_HZ))
    try:
        wait_for(lambda: collector.points() >= 100, 30.0, "100 points")
        stats = link.stats()
    finally:
        link.stop()
    cfg = device.config
    assert link.identity is not None and link.identity.clock_hz == cfg.clock_hz
    assert (stats.serial, stats.boot_id, stats.protocol_version) == (cfg.serial, cfg.boot_id, "1.0")
    assert stats.firmware == ".".join(map(str, cfg.firmware))
    assert (stats.crc_errors, stats.length_errors, stats.sequence_gaps) == (0, 0, 0)
    assert (stats.unknown_types, stats.encoder_error_frames) == (0, 0)
    check_points(cfg, collector)
    us_per_sample = 1e6 / RATE_HZ  # 10 000 ticks at 2 MHz
    assert_periodic(collector.column("device_time_us"), collector.column("flags"), us_per_sample)
    assert device.stop()["crc_errors"] == 0


def test_the_driver_unwraps_the_32_bit_sample_time(spec_device) -> None:
    wrap_s = WRAP / 2_000_000
    device = spec_device(uptime_s=wrap_s - 0.4)
    collector = Collector()
    link = start_link(device, collector, LinkTiming(RATE_HZ))
    try:
        wait_for(lambda: collector.points() >= 200, 30.0, "200 points")
    finally:
        link.stop()
    device_us = collector.column("device_time_us")
    assert device_us[0] < wrap_s * 1e6 < device_us[-1]
    assert_periodic(device_us, collector.column("flags"), 1e6 / RATE_HZ)
    check_points(device.config, collector)


def test_each_probe_event_is_delivered_once_across_a_hung_arm(spec_device) -> None:
    device = spec_device(probe_ms=20, probe_count=60)
    collector = Collector()
    timing = LinkTiming(RATE_HZ, stale_timeout_s=0.4, command_timeout_s=0.2)
    link = start_link(device, collector, timing, reconnect=Reconnect(0.05, 0.2))
    try:
        wait_for(lambda: len(collector.stored) >= 10, 30.0, "ten probe events")
        device.pause()
        wait_for(lambda: not link.stats().connected, 30.0, "the link to go stale")
        device.resume()
        wait_for(lambda: len(collector.stored) >= 60, 30.0, "all 60 probe events")
        assert link.sync(), "a PING behind every replay: a duplicate would be in by now"
        stats = link.stats()
    finally:
        link.stop()
    ids = [e.event_id for e in collector.stored]
    assert sorted(ids) == list(range(1, 61)), "every event exactly once"
    assert {e.boot_id for e in collector.stored} == {device.config.boot_id}
    assert stats.reconnects >= 1 and stats.triggers_lost == 0
    by_id = {e.event_id: e.point for e in collector.stored}
    assert {p.counts for p in by_id.values()} == {device.config.counts}
    np.testing.assert_allclose([p.q_deg for p in by_id.values()], [device.config.q_deg] * 60)
    times = [by_id[i].device_time_us for i in range(1, 61)]
    assert set(np.diff(times)) == {20_000}  # latched at the trigger, 40 000 ticks apart


def test_probe_events_lost_on_the_line_are_re_requested_and_delivered_once(spec_device) -> None:
    # event 32, the last one, is lost too: only the SEQ gap shows it
    device = spec_device(probe_ms=20, probe_count=32, lose_every=4)
    collector = Collector()
    link = start_link(device, collector, LinkTiming(RATE_HZ))
    try:
        wait_for(lambda: len(collector.stored) >= 32, 30.0, "all 32 probe events")
        assert link.sync()
        stats = link.stats()
    finally:
        link.stop()
    assert sorted(e.event_id for e in collector.stored) == list(range(1, 33))
    assert [e.event_id for e in collector.stored if e.replayed] == list(range(4, 33, 4))
    assert stats.sequence_gaps == 8 and stats.triggers_lost == 0


def test_events_fired_while_no_host_is_connected_are_replayed_after_a_replug(spec_device) -> None:
    device = spec_device(probe_ms=20, probe_count=40)
    collector = Collector()
    first = start_link(device, collector, LinkTiming(RATE_HZ))
    try:
        wait_for(lambda: len(collector.stored) >= 5, 30.0, "five probe events")
    finally:
        first.stop()
    device.wait_note("probes-done")  # the arm keeps triggering with the port closed
    boot = (device.config.serial, device.config.boot_id)
    delivered = {boot: max(e.event_id for e in collector.stored)}
    second = start_link(device, collector, LinkTiming(RATE_HZ), delivered_events=delivered)
    try:
        wait_for(lambda: len(collector.stored) >= 40, 30.0, "all 40 probe events")
        assert second.sync()
    finally:
        second.stop()
    assert sorted(e.event_id for e in collector.stored) == list(range(1, 41))
    replayed = [e.event_id for e in collector.stored if e.replayed]
    assert replayed and min(replayed) == delivered[boot] + 1
