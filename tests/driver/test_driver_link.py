"""ArmLink against the real emulator on a real pty: points, triggers, versions, clock, errors."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np
import pytest
from driver_rig import EngineServer, wait_for

from aacmm_daemon.driver import (
    ArmLink,
    ButtonChange,
    CompensationModel,
    LinkState,
    LinkTiming,
    PointPipeline,
    Reconnect,
)
from aacmm_daemon.emulator import EmulatedArm, Faults, PtyEmulator
from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points

CPR = 1 << 24


def angles(counts: np.ndarray) -> np.ndarray:
    q = np.asarray(counts, dtype=float) / CPR * 360.0
    q[q > 180.0] -= 360.0
    return q


def test_points_equal_probe_points_of_the_emulators_pose(rig) -> None:
    pose = np.array([12.5, -33.0, 47.25, 91.0, -120.5, 170.0])
    arm = EmulatedArm(seed=3, initial_pose=pose)
    r = rig(arm)
    wait_for(lambda: r.points_since(0) >= 300, 5.0, "300 points")
    counts, q_deg, xyz = r.columns("counts", "q_deg", "xyz_mm")
    expected = arm.counts_for(pose)
    assert (counts == expected).all()
    np.testing.assert_allclose(q_deg, angles(expected)[None].repeat(len(q_deg), 0), atol=1e-12)
    np.testing.assert_allclose(xyz, probe_points(paper_truth(), q_deg), rtol=0, atol=1e-9)
    assert np.abs(xyz - probe_points(paper_truth(), [pose])).max() < 1e-3, "encoder resolution"
    assert {b.parameter_set_id for b in r.batches()} == {1}
    device_us = r.column("device_time_us")
    assert (np.diff(device_us) == 1000).all(), "1 kHz stream, 1 MHz clock, nothing lost"
    assert abs(r.column("host_time")[-1] - time.time()) < 1.0
    latest = r.pipeline.latest()
    assert latest.parameter_set_id == 1 and latest.counts == tuple(expected)
    stats = r.link.stats()
    assert stats.connected and stats.state == "streaming"
    assert (stats.firmware, stats.protocol_version) == ("1.0.0", "1.1")
    assert (stats.serial, stats.boot_id) == (arm.serial, arm.boot_id)
    assert stats.crc_errors == stats.sequence_gaps == stats.reconnects == 0
    assert stats.points_computed >= 300 and stats.frames_received > stats.points_computed - 10
    assert r.link.identity.counts_per_rev == (CPR,) * 6
    wait_for(lambda: r.link.stats().frame_rate_hz > 500, 3.0, "a measured frame rate")
    assert stats.to_dict()["state_transitions"]["handshake->streaming"] == 1


def test_parameter_swap_mid_stream_is_atomic_and_labelled(rig) -> None:
    arm = EmulatedArm(seed=4)
    arm.follow_trajectory(speed=2.0)
    r = rig(arm)
    sets = {1: paper_truth(), 2: ParameterSet.nominal()}
    wait_for(lambda: r.points_since(0) >= 50, 5.0, "first points")
    for k in range(60):
        r.link.model.set(2 - k % 2, sets[2 - k % 2])
        seen = r.points_since(0)
        wait_for(lambda seen=seen: r.points_since(seen) > 0, 30.0, "a batch between swaps")
    r.link.model.set(2, sets[2])
    seen = r.points_since(0)
    wait_for(lambda: r.points_since(seen) >= 50, 5.0, "points after the swaps")
    batches = r.batches()
    for batch in batches:
        expected = probe_points(sets[batch.parameter_set_id], batch.q_deg)
        np.testing.assert_allclose(batch.xyz_mm, expected, rtol=0, atol=1e-9)
    assert {b.parameter_set_id for b in batches} == {1, 2}
    assert batches[-1].parameter_set_id == 2
    assert r.pipeline.latest().parameter_set_id == 2


def test_a_trigger_uses_the_latched_counts_not_the_next_sample(rig) -> None:
    arm = EmulatedArm(seed=5)
    arm.follow_trajectory(speed=3.0)
    r = rig(arm)
    wall = time.time() - time.monotonic()
    fired = []
    for _ in range(6):
        seen = r.points_since(0)  # the arm moves on between triggers: 40 samples, 40 ms
        wait_for(lambda seen=seen: r.points_since(seen) >= 40, 30.0, "the arm to move on")
        instant = arm.now()
        fired.append((arm.trigger(at=instant), instant))
    wait_for(lambda: len(r.stored) == 6, 5.0, "six triggers stored")
    # Stored first, then announced: the collector thread drains the subscription after.
    wait_for(lambda: len(r.triggers()) == 6, 5.0, "six triggers announced")
    assert [e.event_id for e in r.stored] == [eid for eid, _ in fired]
    assert [e.event_id for e in r.triggers()] == [eid for eid, _ in fired]
    # A trigger is announced as soon as it is read; the sample after the last one may come later.
    last = r.stored[-1].point.device_time_us
    wait_for(lambda: r.columns("device_time_us")[0][-1] > last, 5.0, "a sample after the last")
    live_t, live_counts = r.columns("device_time_us", "counts")
    for event, (_, instant) in zip(r.stored, fired, strict=True):
        point = event.point
        latched = arm.counts_for(arm.q_deg_at(instant))
        assert point.counts == tuple(latched)
        assert point.device_time_us == arm.device_ticks(instant)
        assert abs(point.host_time - (instant + wall)) < 1e-3
        assert not event.replayed and event.boot_id == arm.boot_id
        expected = probe_points(paper_truth(), [point.q_deg])[0]
        assert np.allclose((point.x_mm, point.y_mm, point.z_mm), expected, rtol=0, atol=1e-9)
        after = np.searchsorted(live_t, point.device_time_us, side="right")
        assert not (live_counts[after] == latched).all(), "the arm moved: the next sample differs"


@pytest.mark.parametrize(("version", "accepted"), [((2, 0), False), ((1, 9), True)])
def test_protocol_major_mismatch_is_refused(
    rig, caplog: pytest.LogCaptureFixture, version: tuple[int, int], accepted: bool
) -> None:
    arm = EmulatedArm(seed=6, protocol_version=version)
    with caplog.at_level(logging.ERROR, logger="aacmm_daemon.driver"):
        r = rig(arm, start=False, reconnect=Reconnect(0.05, 0.2, incompatible_s=0.2))
        r.start(wait=accepted)
        if accepted:
            assert r.link.stats().protocol_version == "1.9"
            return
        wait_for(
            lambda: r.link.stats().state_transitions.get("handshake->incompatible", 0) >= 2,
            5.0,
            "two refused handshakes",
        )
    stats = r.link.stats()
    assert r.link.state is LinkState.INCOMPATIBLE and not stats.connected
    assert not r.link.wait_connected(0.3)
    assert stats.points_computed == 0 and r.pipeline.latest() is None and r.items == []
    assert r.port.stats().samples_sent == 0, "the arm was never asked to stream"
    assert stats.protocol_version == "2.0"
    assert "speaks protocol 2.0" in stats.last_error and "1.x" in stats.last_error
    assert any(rec.levelno == logging.ERROR and "2.0" in rec.getMessage() for rec in caplog.records)


def test_clock_sync_follows_the_emulators_clock_across_the_32_bit_wrap(rig) -> None:
    arm = EmulatedArm(seed=7, clock_drift_ppm=60.0, clock_offset_ticks=2**32 - 1_500_000)
    r = rig(arm)
    sync = r.link.protocol.measurement.clock_sync

    def spanned() -> bool:  # the round trips the fit keeps span 2.5 s, across the wrap
        pairs = list(sync._pairs)
        return len(pairs) > 2 and pairs[-1][0] - pairs[0][0] >= 2.5 and sync.last_clock > 2**32

    wait_for(spanned, 30.0, "round trips over 2.5 s")
    now = time.monotonic()
    errors = [sync.host_time_one(arm.device_ticks(t)) - t for t in now - 0.01 * np.arange(20)]
    # The device read its clock somewhere within each round trip, and how the delay splits
    # between the two ways cannot be seen from the host: on a loaded machine the typical
    # round trip, not a fixed figure, bounds what can be asked.
    rtt_s = float(np.median([rtt for _, _, rtt in sync._pairs]))
    limit = max(100e-6, rtt_s)  # the median is never below the fastest
    why = f"fastest round trip {sync.min_rtt_s * 1e6:.0f} us, median {rtt_s * 1e6:.0f} us"
    assert np.abs(errors).max() < limit, why
    stats = r.link.stats()
    # Likewise the drift: that bound over the 2.5 s the pairs span.
    assert stats.clock_drift_ppm == pytest.approx(60.0, abs=15.0 + limit / 2.5e-6), why
    now = time.monotonic()
    wall = time.time() - now
    truth_us = (now + wall) * 1e6 - arm.device_ticks(now)
    assert stats.clock_offset_us == pytest.approx(truth_us, abs=max(300, limit * 1e6)), why
    device_us, host = r.columns("device_time_us", "host_time")
    assert device_us[-1] > 2**32 and (np.diff(device_us) == 1000).all()
    host = host[-200:]
    truth = np.array([arm.clock.host_time(int(t)) for t in device_us[-200:]]) + wall
    assert np.abs(host - truth).max() < max(150e-6, limit), why


def test_encoder_errors_yield_no_points_and_are_counted(rig) -> None:
    arm = EmulatedArm(seed=8)
    r = rig(arm)
    wait_for(lambda: r.points_since(0) >= 20, 5.0, "first points")
    arm.set_encoder_error(3)
    wait_for(lambda: r.link.stats().encoder_error_frames >= 100, 5.0, "refused frames")
    arm.trigger()
    wait_for(lambda: r.link.stats().triggers_rejected == 1, 5.0, "the refused trigger")
    arm.set_encoder_error(3, active=False)
    seen = r.points_since(0)
    wait_for(lambda: r.points_since(seen) >= 20, 5.0, "points after the error cleared")
    assert not (r.column("flags") & 0x3F00).any()
    assert r.stored == [] and r.link.stats().triggers_delivered == 0


def test_a_stalled_arm_is_stale_and_the_link_reconnects(rig) -> None:

    arm = EmulatedArm(seed=9)
    r = rig(
        arm,
        faults=Faults(stall_per_s=0.7, stall_s=0.6, seed=2),
        timing=LinkTiming(stale_timeout_s=0.25),
    )
    wait_for(lambda: "no frame" in (r.link.last_error or ""), 10.0, "a stale link")
    wait_for(lambda: r.link.wait_connected(0) and r.link.stats().reconnects >= 1, 10.0, "reconnect")
    transitions = r.link.stats().state_transitions
    assert transitions["streaming->backoff"] >= 1 and transitions["backoff->connecting"] >= 1
    assert any(e.kind == "StaleLinkError" for e in r.link.errors)


def test_reconnect_through_a_symlink_that_disappears_and_reappears(rig, tmp_path) -> None:
    arm = EmulatedArm(seed=10, initial_pose=[5, 10, 15, 20, 25, 30])
    errors: list[Exception] = []
    r = rig(arm, start=False, on_error=errors.append)
    link = tmp_path / "aacmm"
    link.symlink_to(r.port.path)
    r.retarget(str(link))
    r.start()
    wait_for(lambda: r.points_since(0) >= 20, 5.0, "first points")
    first = r.port.path
    link.unlink()  # udev removes /dev/aacmm when the arm is unplugged
    second = r.port.replug()
    wait_for(lambda: not r.link.wait_connected(0), 5.0, "the unplug to be noticed")
    during = arm.trigger()  # the arm stays powered: this trigger must not be lost
    wait_for(lambda: any("does not exist" in str(e) for e in errors), 5.0, "a failed reopen")
    link.symlink_to(second)
    assert r.link.wait_connected(5.0)
    seen = r.points_since(0)
    wait_for(lambda: r.points_since(seen) >= 20, 5.0, "points after replug")
    wait_for(lambda: [e.event_id for e in r.stored] == [during], 5.0, "the trigger from unplugged")
    assert first != second and r.link.transport.resolved == second
    stats = r.link.stats()
    assert stats.reconnects == 1 and stats.boot_id == arm.boot_id
    held = arm.counts_for(arm.q_deg())
    assert (r.column("counts") == held).all()
    assert r.stored[0].point.counts == tuple(held)


def test_stop_sends_stop_stream_and_a_stopped_pipeline_sees_nothing_more(rig) -> None:
    arm = EmulatedArm(seed=12)
    r = rig(arm)
    wait_for(lambda: r.points_since(0) >= 10, 5.0, "first points")
    r.link.stop()
    assert r.link.state is LinkState.DISCONNECTED
    wait_for(lambda: not r.port.engine.streaming, 2.0, "the arm to stop streaming")
    count = r.link.stats().points_computed
    assert r.link.reader_thread is not None and not r.link.reader_thread.is_alive()
    assert r.link.stats().points_computed == count


def test_a_missing_device_is_reported_not_raised() -> None:
    errors: list[Exception] = []
    states: list[LinkState] = []
    done = threading.Event()

    def on_error(exc: Exception) -> None:
        errors.append(exc)
        done.set()

    link = ArmLink(
        "/nonexistent/aacmm",
        PointPipeline(),
        reconnect=Reconnect(initial_s=0.01),
        on_error=on_error,
        on_state=states.append,
    )
    link.start()
    assert done.wait(5.0)
    link.stop()
    assert "does not exist" in str(errors[0]) and "plugged in" in str(errors[0])
    assert link.stats().last_error.startswith("TransportError")
    assert LinkState.CONNECTING in states and states[-1] is LinkState.DISCONNECTED
    assert link.stats().errors >= 1


def test_a_socket_url_streams_like_a_serial_port() -> None:
    arm = EmulatedArm(seed=13, initial_pose=[1, 2, 3, 4, 5, 6])
    pipeline = PointPipeline()
    truth = CompensationModel(paper_truth(), 1)
    with EngineServer(arm) as server:
        link = ArmLink(f"socket://127.0.0.1:{server.port}", pipeline, model=truth)
        link.start()
        try:
            assert link.wait_connected(5.0), link.last_error
            wait_for(lambda: link.stats().points_computed >= 50, 5.0, "points over TCP")
            arm.trigger()
            wait_for(lambda: pipeline.triggers_delivered == 1, 5.0, "a trigger over TCP")
        finally:
            link.stop()
    assert pipeline.latest().counts == tuple(arm.counts_for(arm.q_deg()))
    assert link.stats().crc_errors == 0


def test_a_port_that_echoes_is_no_arm() -> None:
    errors: list[Exception] = []
    timing = LinkTiming(command_timeout_s=0.05)
    link = ArmLink("loop://", PointPipeline(), timing=timing, on_error=errors.append)
    link.start()
    wait_for(lambda: bool(errors), 5.0, "the handshake to give up")
    link.stop()
    # SPEC section 16: STOP_STREAM comes first; its own echo is no answer (section 9 rule 6).
    assert "no valid answer to STOP_STREAM" in str(errors[0]) and "AACMM arm" in str(errors[0])
    assert link.stats().points_computed == 0 and link.identity is None


def test_events_gone_from_the_arms_ring_are_counted_lost(
    rig, caplog: pytest.LogCaptureFixture
) -> None:
    arm = EmulatedArm(seed=14, event_ring_size=2)
    fired = [arm.trigger() for _ in range(6)]
    assert fired == [1, 2, 3, 4, 5, 6]
    with caplog.at_level(logging.ERROR, logger="aacmm_daemon.driver"):
        # A restarted daemon whose store already holds event 1 of this boot.
        r = rig(arm, delivered_events={(arm.serial, arm.boot_id): 1})
        # Counted, then logged, on the reader thread: wait for the log line, not the count.
        wait_for(lambda: "never received" in caplog.text, 5.0, "events 2-4 reported lost")
        wait_for(lambda: len(r.stored) == 2, 5.0, "the held events delivered")
    assert sorted(e.event_id for e in r.stored) == [5, 6]
    assert "2, 3, 4" in caplog.text and r.link.stats().triggers_lost == 3
    assert r.link.stats().triggers_delivered == 2


def test_button_changes_reach_subscribers_with_device_and_host_time(rig) -> None:
    arm = EmulatedArm(seed=15)
    r = rig(arm)
    wait_for(lambda: r.points_since(0) >= 10, 5.0, "first points")
    before = arm.clock.ticks_now()
    arm.press(2)
    arm.release(2)
    wait_for(lambda: len([i for i in r.items if isinstance(i, ButtonChange)]) == 2, 5.0, "edges")
    down, up = [i for i in list(r.items) if isinstance(i, ButtonChange)]
    assert (down.buttons, down.changed, up.buttons, up.changed) == (2, 2, 0, 2)
    assert before <= down.device_time_us <= up.device_time_us
    assert abs(down.host_time - time.time()) < 1.0


def test_a_restarted_host_owns_what_fired_after_first_contact_and_nothing_before(rig) -> None:
    """SPEC 11.2: T0, recorded at first contact, is the whole record until a trigger lands."""
    arm = EmulatedArm(seed=16)
    assert [arm.trigger(), arm.trigger()] == [1, 2]  # nobody listened: nobody's
    contacts: list[tuple[int, int, str]] = []
    r = rig(arm, on_contact=lambda *contact: contacts.append(contact))
    assert contacts == [(arm.boot_id, contacts[0][1], arm.serial)]
    r.link.stop()
    assert [arm.trigger() for _ in range(3)] == [3, 4, 5]  # fired while the host was down
    boot_id, t0, _ = contacts[0]
    r.link = ArmLink(r.port.path, r.pipeline, delivered_events={(arm.serial, boot_id): (t0, None)})
    r.link.start()
    wait_for(lambda: len(r.stored) == 3, 5.0, "the triggers fired while the host was down")
    # A frame lost at the reconnection is re-requested and delivered after the later ids.
    assert sorted(e.event_id for e in r.stored) == [3, 4, 5]
    assert len(contacts) == 1, "the second host met no new boot"
    stats = r.link.stats()
    assert (stats.triggers_lost, stats.triggers_delivered) == (0, 3)


def test_a_failing_contact_record_is_reported_and_the_link_streams_on(rig) -> None:
    def refuse(boot_id: int, t0_ticks: int, serial: str) -> None:
        raise OSError("disk full")

    arm = EmulatedArm(seed=17)
    r = rig(arm, on_contact=refuse)
    assert "could not record first contact" in (r.link.last_error or "")
    arm.trigger()
    wait_for(lambda: len(r.stored) == 1, 5.0, "a trigger owned all the same")


def test_a_compatible_arm_replacing_an_incompatible_one_is_identified_again(rig, tmp_path) -> None:
    """F2: after a protocol 2.0 arm, a 1.x arm plugged into the same port is identified
    within the (short) re-identify period and streams; the 2.0 arm only ever got IDENTIFY."""
    assert ArmLink("/dev/null", PointPipeline()).reconnect.incompatible_s <= 1.0
    old = EmulatedArm(seed=13, protocol_version=(2, 0))
    r = rig(old, start=False, link_path=tmp_path / "arm")
    r.start(wait=False)
    wait_for(lambda: r.link.state is LinkState.INCOMPATIBLE, 30.0, "the 2.0 arm refused")
    wait_for(
        lambda: r.link.stats().state_transitions.get("handshake->incompatible", 0) >= 2,
        30.0,
        "the 2.0 arm identified again",
    )
    assert r.port.stats().samples_sent == 0
    r.port.stop()
    new = EmulatedArm(seed=14)
    r.port = PtyEmulator(new, link=tmp_path / "arm").start()
    assert r.link.wait_connected(30.0), r.link.last_error
    stats = r.link.stats()
    assert (stats.serial, stats.protocol_version) == (new.serial, "1.1")
    seen = r.points_since(0)
    wait_for(lambda: r.points_since(seen) >= 20, 30.0, "points from the new arm")
