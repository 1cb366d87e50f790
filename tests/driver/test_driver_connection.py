"""The link's protocol duties against a real emulated arm: SPEC sections 9, 10, 11.2, 14, 16."""

from __future__ import annotations

import logging
import socket

import numpy as np
import pytest
import serial
from driver_rig import EngineServer, wait_for

from aacmm_daemon.driver import (
    ArmLink,
    CompensationModel,
    LinkState,
    LinkTiming,
    PointPipeline,
    Reconnect,
    StaleLinkError,
)
from aacmm_daemon.emulator import EmulatedArm, Faults
from aacmm_daemon.kinematics import paper_truth
from firmware_protocol import Identify, MessageType, StartStream, StopStream, encode

POSE = [5.0, 10.0, 15.0, 20.0, 25.0, 30.0]


def test_a_new_host_stops_the_previous_hosts_stream_first_and_takes_its_frames_calmly() -> None:
    arm = EmulatedArm(seed=30, initial_pose=POSE)
    pipeline = PointPipeline()
    truth = CompensationModel(paper_truth(), 1)
    errors: list[Exception] = []
    with EngineServer(arm, uart=True) as server:
        with socket.create_connection(("127.0.0.1", server.port)) as previous:
            previous.sendall(encode(Identify(), 0) + encode(StartStream(250), 1))
            wait_for(lambda: server.engine.rate_hz == 250, 2.0, "the previous host's stream")
        arm.trigger()  # nobody listens: it predates the new host's first contact
        link = ArmLink(server.url, pipeline, model=truth, on_error=errors.append)
        link.start()
        try:
            assert link.wait_connected(5.0), link.last_error
            wait_for(lambda: link.stats().points_computed >= 100, 5.0, "points")
        finally:
            link.stop()
    sent = server.commands[1]
    assert sent[:2] == [MessageType.STOP_STREAM, MessageType.IDENTIFY], "SPEC section 16 step 1"
    assert MessageType.RESEND_EVENTS not in sent, (
        "no RESEND_EVENTS for a boot met for the first time"
    )
    stats = link.stats()
    assert errors == [] and stats.errors == 0 and stats.last_error is None
    assert stats.triggers_delivered == stats.triggers_lost == 0
    assert pipeline.latest().counts == tuple(arm.counts_for(POSE))


def test_a_fault_keeps_the_link_alive_with_pings_and_the_stream_resumes_when_it_clears(rig) -> None:
    arm = EmulatedArm(seed=31)
    r = rig(arm, timing=LinkTiming(stale_timeout_s=0.3))
    wait_for(lambda: r.points_since(0) >= 50, 5.0, "first points")
    arm.set_error_code(0x42)
    wait_for(lambda: r.link.state is LinkState.IDLE, 2.0, "the link to see the arm idle")
    before = r.port.stats().commands
    # PING at stale_timeout / 2 of silence: five answered ones span more than two stale
    # timeouts without a SAMPLE, and the link must not have reconnected meanwhile.
    wait_for(lambda: r.port.stats().commands - before >= 5, 30.0, "PINGs while idle")
    assert r.link.sync()
    stats = r.link.stats()
    assert stats.reconnects == 0 and not stats.connected and stats.device_error_code == 0x42
    assert "fault code 66" in stats.last_error and r.link.errors[-1].kind == "ArmFaultError"
    arm.set_error_code(0)
    assert r.link.wait_connected(3.0), "START_STREAM again once the fault has cleared"
    seen = r.points_since(0)
    wait_for(lambda: r.points_since(seen) >= 50, 5.0, "points after the fault")
    stats = r.link.stats()
    assert stats.reconnects == 0 and stats.device_error_code == 0
    transitions = stats.state_transitions
    assert transitions["streaming->idle"] == 1 and transitions["idle->streaming"] == 1


def test_an_arm_at_fault_at_connection_is_idle_not_a_reconnect_loop(rig) -> None:
    arm = EmulatedArm(seed=32)
    arm.set_error_code(7)
    r = rig(arm, start=False)
    r.start(wait=False)
    wait_for(lambda: r.link.state is LinkState.IDLE, 5.0, "the handshake to end idle")
    before = r.port.stats().commands
    wait_for(lambda: r.port.stats().commands - before >= 5, 30.0, "PINGs while idle")
    stats = r.link.stats()
    assert stats.reconnects == 0 and stats.device_error_code == 7
    assert stats.state_transitions["handshake->idle"] == 1
    assert r.port.stats().samples_sent == 0
    arm.set_error_code(0)
    assert r.link.wait_connected(3.0)
    wait_for(lambda: r.points_since(0) >= 20, 5.0, "points")


def test_a_stale_timeout_below_the_protocols_limit_is_raised_and_said_once(
    rig, tmp_path, caplog: pytest.LogCaptureFixture
) -> None:
    assert ArmLink("/dev/null", PointPipeline()).timing.stale_timeout_s == 0.5, "the default"
    arm = EmulatedArm(seed=33)
    with caplog.at_level(logging.WARNING, logger="aacmm_daemon.driver"):
        r = rig(arm, link_path=tmp_path / "arm", timing=LinkTiming(rate_hz=5, stale_timeout_s=0.1))
        # SAMPLEs 0.2 s apart: a 0.1 s timeout would call the link stale between any two
        wait_for(lambda: r.points_since(0) >= 6, 30.0, "six points at 5 Hz")
        assert r.link.sync()
        assert r.link.stats().reconnects == 0 and r.link.stats().stale_timeout_s == 2.0
        r.port.replug()
        wait_for(lambda: r.link.stats().reconnects == 1, 5.0, "the reconnect")
        assert r.link.wait_connected(5.0)
    said = [rec for rec in caplog.records if "below the protocol's limit" in rec.getMessage()]
    assert len(said) == 1 and "2.000 s" in said[0].getMessage()


def test_an_arm_that_stops_answering_commands_makes_the_link_stale() -> None:
    arm = EmulatedArm(seed=34)
    errors: list[Exception] = []
    pipeline = PointPipeline()
    truth = CompensationModel(paper_truth(), 1)
    with EngineServer(arm) as server:
        link = ArmLink(
            server.url,
            pipeline,
            model=truth,
            on_error=errors.append,
            reconnect=Reconnect(max_s=0.2),
        )
        link.start()
        try:
            assert link.wait_connected(5.0), link.last_error
            server.deaf = True  # SAMPLEs keep coming: only the clock queries can tell
            wait_for(lambda: any(isinstance(e, StaleLinkError) for e in errors), 5.0, "stale")
            server.deaf = False
            wait_for(lambda: link.stats().reconnects >= 1, 5.0, "a new connection")
            assert link.wait_connected(5.0)
        finally:
            link.stop()
    stale = next(e for e in errors if isinstance(e, StaleLinkError))
    assert "GET_CLOCK was not answered (3 attempts)" in str(stale)
    assert link.stats().command_retries >= 2


def test_triggers_from_before_the_first_contact_are_neither_delivered_nor_lost(rig) -> None:
    arm = EmulatedArm(seed=35)
    old = [arm.trigger() for _ in range(5)]  # the arm was used before the daemon started
    r = rig(arm)
    wait_for(lambda: r.points_since(0) >= 20, 5.0, "first points")
    new = [arm.trigger(), arm.trigger()]
    wait_for(lambda: len(r.stored) == 2, 5.0, "the two new triggers")
    assert r.link.sync()  # anything replayed would have come before this PING's answer
    assert old == [1, 2, 3, 4, 5] and [e.event_id for e in r.stored] == new == [6, 7]
    stats = r.link.stats()
    assert stats.triggers_lost == 0 and stats.triggers_delivered == 2
    assert r.port.engine.stats.replays == 0, "no RESEND_EVENTS at first contact"


def test_a_seq_gap_on_a_first_met_boot_does_not_replay_the_events_before_t0(rig) -> None:
    arm = EmulatedArm(seed=36)
    r = rig(arm, start=False, faults=Faults(corrupt_rate=3e-4, seed=36))
    with serial.Serial(r.port.path, timeout=0.05) as previous:  # saw the first 100 triggers
        previous.write(encode(StopStream(), 0))
        for _ in range(100):
            arm.trigger()
        wait_for(lambda: r.port.engine.stats.events == 100, 5.0, "the old triggers sent")
        previous.read(8192)
    r.start()
    wait_for(lambda: r.link.stats().sequence_gaps > 2, 10.0, "SEQ gaps after first contact")
    assert r.port.engine.stats.replays == 0, "nothing known of the ids: nothing to ask"
    fired = []
    for i in range(3):
        fired.append(arm.trigger())
        wait_for(lambda i=i: len(r.stored) > i, 30.0, f"trigger {fired[-1]}")
    wait_for(lambda: sorted(e.event_id for e in r.stored) == fired, 5.0, "the new triggers")
    assert fired == [101, 102, 103] and r.link.stats().triggers_lost == 0
    assert r.port.engine.stats.replays < 60, "the ids below the first owned one, in one chunk"
    assert np.unique([e.event_id for e in r.stored]).size == 3
