"""PtyEmulator on a real pseudo-terminal, read through pyserial as the driver reads it."""

from __future__ import annotations

import itertools
import os
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
import serial
from waiting import wait_for as poll

from aacmm_daemon.emulator import EmulatedArm, EventIdsExhaustedError, Faults
from aacmm_daemon.emulator.device import NON_SAMPLE_ROOM
from aacmm_daemon.emulator.port import PtyEmulator
from aacmm_daemon.emulator.pty_link import PtyLinkError
from firmware_protocol import (
    Ack,
    Flag,
    Identify,
    IdentifyReply,
    Nak,
    ProbeEvent,
    ResendEvents,
    StartStream,
    Status,
    StopStream,
)

if TYPE_CHECKING:
    from conftest import PtyHost

POSE = [5.0, -15.0, 25.0, -35.0, 45.0, -55.0]
CPR = 1 << 24
EXACT = [round(q / 360 * CPR) % CPR for q in POSE]

OpenHost = Callable[[str], "PtyHost"]


@pytest.fixture
def arm() -> EmulatedArm:
    arm = EmulatedArm(seed=21)
    arm.set_pose(POSE)
    return arm


@pytest.fixture
def serve(arm: EmulatedArm) -> Iterator[Callable[..., PtyEmulator]]:
    ports: list[PtyEmulator] = []

    def start(**kwargs: object) -> PtyEmulator:
        port = PtyEmulator(arm, **kwargs).start()
        ports.append(port)
        return port

    yield start
    for port in ports:
        port.stop()


def _wait_for(condition: Callable[[], bool], timeout: float = 5.0) -> None:
    poll(condition, timeout)


def test_streams_1khz_through_pyserial_with_nothing_lost(
    serve: Callable[..., PtyEmulator], open_host: OpenHost, arm: EmulatedArm
) -> None:
    arm.follow_trajectory(3)
    port = serve()
    host = open_host(port.path)
    assert isinstance(host.command(Identify())[0].message, IdentifyReply)
    host.command(StartStream(1000))
    started = time.monotonic()
    host.read(5.0)
    elapsed = time.monotonic() - started
    samples = host.all_samples()
    stats = host.decoder.stats
    assert stats.sequence_gaps == 0 and stats.crc_errors == 0 and stats.bytes_discarded == 0
    assert np.all(np.diff(samples["time"].astype(np.int64)) == 1000)
    assert not np.any(samples["flags"] & Flag.SAMPLE_OVERRUN)
    assert abs(len(samples) - 1000 * elapsed) < 0.05 * 1000 * elapsed + 100
    ticks = samples["time"].astype(np.int64)  # no wrap within 71 minutes of boot
    expected = arm.counts_for(arm.motion.at_many(arm.clock.host_times(ticks)))
    assert np.array_equal(samples["counts"], expected)
    assert port.stats().overruns == 0


def test_symlink_follows_replug_and_the_event_ring_survives(
    serve: Callable[..., PtyEmulator], open_host: OpenHost, arm: EmulatedArm, tmp_path: Path
) -> None:
    link = tmp_path / "aacmm"
    seen: list[str] = []
    port = serve(link=link, on_pty=seen.append)
    first_path = port.path
    assert os.readlink(link) == first_path
    host = open_host(str(link))
    boot = host.command(Identify())[0].message.boot_id
    host.command(StartStream(200))
    arm.trigger()
    arm.trigger()
    host.read(0.2)
    new_path = port.replug()
    assert new_path != first_path and os.readlink(link) == new_path
    assert seen == [first_path, new_path]
    with pytest.raises(serial.SerialException):
        host.read(0.5)
    again = open_host(str(link))
    assert again.command(Identify())[0].message.boot_id == boot
    frames = again.command(ResendEvents(1, 255))
    replays = [f.message for f in frames if isinstance(f.message, ProbeEvent)]
    assert [e.event_id for e in replays] == [1, 2]
    assert all(e.flags & Flag.REPLAY and list(e.counts) == EXACT for e in replays)
    assert isinstance(frames[-1].message, Ack)
    assert port.stats().reconnects == 1


def test_closing_the_port_stops_the_stream(
    serve: Callable[..., PtyEmulator], open_host: OpenHost
) -> None:
    port = serve()
    host = open_host(port.path)
    host.command(StartStream(500))
    _wait_for(lambda: port.engine.streaming)
    host.close()
    _wait_for(lambda: not port.engine.streaming)
    again = open_host(port.path)
    again.read(0.3)
    assert len(again.all_samples()) == 0


def test_trigger_while_idle_is_sent_at_once(
    serve: Callable[..., PtyEmulator], open_host: OpenHost, arm: EmulatedArm
) -> None:
    port = serve()
    host = open_host(port.path)
    host.command(StopStream())
    event_id = arm.trigger()
    host.read(0.3)
    (event,) = [f.message for f in host.frames if isinstance(f.message, ProbeEvent)]
    assert event.event_id == event_id and list(event.counts) == EXACT


def test_a_host_that_stops_reading_gets_overruns_not_gaps(
    serve: Callable[..., PtyEmulator], open_host: OpenHost
) -> None:
    port = serve(tx_buffer_bytes=1024)
    host = open_host(port.path)
    host.command(StartStream(1000))
    _wait_for(lambda: port.stats().overruns > 0, timeout=20.0)
    host.read(1.5)
    samples = host.all_samples()
    assert np.any(samples["flags"] & Flag.SAMPLE_OVERRUN)
    assert host.decoder.stats.sequence_gaps == 0
    statuses = [f.message for f in host.frames if isinstance(f.message, Status)]
    assert statuses and statuses[-1].overruns > 0


def test_faults_damage_the_stream_but_valid_frames_still_decode(
    serve: Callable[..., PtyEmulator], open_host: OpenHost
) -> None:
    faults = Faults(corrupt_rate=0.001, drop_rate=0.0005, garbage_per_s=20.0, seed=5)
    port = serve(faults=faults)
    host = open_host(port.path)
    for _ in range(3):
        try:
            host.command(StartStream(1000), timeout=0.5)
            break
        except AssertionError:
            continue
    host.read(2.0)
    stats = host.decoder.stats
    assert stats.crc_errors > 0 and stats.bytes_discarded > 0 and stats.sequence_gaps > 0
    samples = host.all_samples()
    assert len(samples) > 1000
    assert np.all(samples["counts"] == EXACT)
    assert np.all(samples["time"] % 1000 == samples["time"][0] % 1000)
    injected = port.stats().faults
    assert injected["corrupted_bytes"] > 0 and injected["dropped_bytes"] > 0
    assert injected["garbage_bursts"] > 0


def test_stalls_pause_output_without_losing_samples(
    serve: Callable[..., PtyEmulator], open_host: OpenHost
) -> None:
    port = serve(faults=Faults(stall_per_s=4.0, stall_s=0.1, seed=2))
    host = open_host(port.path)
    host.command(StartStream(1000), timeout=5.0)
    host.read(1.5)
    samples = host.all_samples()
    assert port.stats().faults["stalls"] > 0
    assert host.decoder.stats.sequence_gaps == 0 and len(samples) > 1000
    assert np.all(np.diff(samples["time"].astype(np.int64)) == 1000)


def test_periodic_disconnects_replug_and_announce_each_pty(
    serve: Callable[..., PtyEmulator], tmp_path: Path
) -> None:
    seen: list[str] = []
    port = serve(link=tmp_path / "arm", faults=Faults(disconnect_every_s=0.2), on_pty=seen.append)
    _wait_for(lambda: port.stats().reconnects >= 3)
    assert len(seen) >= 4 and all(a != b for a, b in itertools.pairwise(seen))
    assert port.stats().faults["disconnects"] >= 3
    assert os.readlink(tmp_path / "arm") == port.path


def test_stop_is_idempotent_and_removes_the_link(arm: EmulatedArm, tmp_path: Path) -> None:
    link = tmp_path / "aacmm"
    port = PtyEmulator(arm, link=link).start()
    path = port.path
    port.stop()
    port.stop()
    assert not link.exists() and not link.is_symlink()
    assert port.path is None and not port.running
    assert path is not None and not port.stats().running


def test_a_regular_file_is_never_replaced_by_the_link(arm: EmulatedArm, tmp_path: Path) -> None:
    precious = tmp_path / "data"
    precious.write_text("keep me")
    with pytest.raises(PtyLinkError, match="not a symlink"):
        PtyEmulator(arm, link=precious).start()
    assert precious.read_text() == "keep me"


def test_bad_commands_over_the_pty_are_answered(
    serve: Callable[..., PtyEmulator], open_host: OpenHost
) -> None:
    port = serve()
    host = open_host(port.path)
    (nak,) = [f.message for f in host.command(StartStream(0)) if isinstance(f.message, Nak)]
    assert nak.error == 2 and port.stats().commands == 1


def test_a_host_that_holds_the_port_without_reading_costs_bounded_memory(
    serve: Callable[..., PtyEmulator], open_host: OpenHost, arm: EmulatedArm
) -> None:
    port = serve(tx_buffer_bytes=1024)
    host = open_host(port.path)
    host.command(StopStream())
    fired = 0
    while port.stats().discarded < 50:  # the pty's own buffer fills first
        for _ in range(20):
            arm.trigger()
        fired += 20
        _wait_for(lambda n=fired: port.engine.stats.events == n)
        assert fired < 1000, "the device never ran out of room"
        assert port.stats().tx_queued <= 1024 + NON_SAMPLE_ROOM
    host.read(0.5)
    arm.trigger()  # the first frame after the discarded ones shows them as a gap
    fired += 1
    host.read(0.2)
    live = sorted(f.message.event_id for f in host.frames if isinstance(f.message, ProbeEvent))
    assert live[-1] == fired
    assert host.decoder.stats.sequence_gaps % 256 == port.stats().discarded % 256
    missing = sorted(set(range(1, fired + 1)) - set(live))
    frames = host.command(ResendEvents(missing[0], 65535), timeout=5.0)
    replayed = {f.message.event_id for f in frames if isinstance(f.message, ProbeEvent)}
    assert set(missing) <= replayed and isinstance(frames[-1].message, Ack)
    assert port.running and port.stats().error is None


def test_the_last_event_id_leaves_the_port_serving(open_host: OpenHost) -> None:
    arm = EmulatedArm(seed=23, last_event_id=2**32 - 2)
    with PtyEmulator(arm) as port:
        host = open_host(port.path)
        host.command(StopStream())
        assert arm.trigger() == 2**32 - 1
        with pytest.raises(EventIdsExhaustedError):
            arm.trigger()
        host.read(0.2)
        events = [f.message for f in host.frames if isinstance(f.message, ProbeEvent)]
        assert [e.event_id for e in events] == [2**32 - 1]
        assert isinstance(host.command(Identify())[0].message, IdentifyReply)
        assert port.running and port.stats().error is None
