"""A noisy, often-replugged line: no wrong point, every trigger exactly once, faults counted."""

from __future__ import annotations

import numpy as np
from driver_rig import wait_for

from aacmm_daemon.driver import LinkTiming
from aacmm_daemon.emulator import EmulatedArm, Faults
from aacmm_daemon.kinematics import paper_truth, probe_points

CPR = 1 << 24
RUN_S = 10.0


def test_fault_run_has_no_wrong_pose_and_every_trigger_exactly_once(rig, tmp_path) -> None:
    rng = np.random.default_rng(11)
    poses = rng.uniform(-175.0, 175.0, size=(48, 6))
    arm = EmulatedArm(seed=11)
    schedule = arm.play_poses(poses, dwell_s=RUN_S / len(poses))
    faults = Faults(
        corrupt_rate=5e-4,
        drop_rate=2e-4,
        garbage_per_s=2.0,
        disconnect_every_s=2.0,
        seed=11,
    )
    # Each replug makes a new pty: the link follows the symlink, as udev keeps /dev/aacmm.
    r = rig(
        arm, faults=faults, link_path=tmp_path / "aacmm", timing=LinkTiming(stale_timeout_s=0.5)
    )
    fired: list[int] = []
    end = arm.now() + RUN_S
    while arm.now() < end:  # a trigger every 0.2-0.4 s of the arm's own clock
        due = arm.now() + rng.uniform(0.2, 0.4)
        wait_for(lambda due=due: arm.now() >= due, 30.0, "the arm's clock to move on")
        fired.append(arm.trigger())
    wait_for(
        lambda: sorted(e.event_id for e in r.stored) == fired, 10.0, "every trigger in the store"
    )
    wait_for(lambda: len(r.triggers()) == len(fired), 2.0, "every trigger announced")
    stats = r.link.stats()
    r.stop()

    # Every trigger exactly once, to the sink and to the subscriber, with the latched counts.
    stored = [e.event_id for e in r.stored]
    assert len(stored) == len(set(stored)) == len(fired)
    assert [e.event_id for e in r.triggers()] == stored
    latched = {e.event_id: e for e in arm.held_events(1, len(fired))[0]}
    for event in r.stored:
        assert event.boot_id == arm.boot_id
        assert event.point.counts == latched[event.event_id].counts
        assert event.point.device_time_us == latched[event.event_id].ticks

    # Every live point is the forward kinematics of counts the emulator really produced.
    counts, q_deg, xyz, device_us = r.columns("counts", "q_deg", "xyz_mm", "device_time_us")
    assert len(counts) > 3000
    q = counts / CPR * 360.0
    q[q > 180.0] -= 360.0
    np.testing.assert_array_equal(q_deg, q)
    np.testing.assert_allclose(xyz, probe_points(paper_truth(), q_deg), rtol=0, atol=1e-9)
    pose_counts = arm.counts_for(poses)
    instants = np.array([arm.clock.host_time(int(t)) for t in device_us])
    index = np.array([schedule.index_at(t) for t in instants])
    matches = (counts == pose_counts[index]).all(axis=1)
    near_switch = np.abs(((instants - schedule.start) / schedule.period_s + 0.5) % 1 - 0.5)
    near_switch = near_switch * schedule.period_s < 0.002
    assert (matches | near_switch).all(), "a point's pose is not the emulator's pose at its time"
    known = {tuple(row) for row in pose_counts.tolist()}
    assert all(tuple(row) in known for row in counts.tolist())
    assert {b.parameter_set_id for b in r.batches()} == {1}

    # The counters show what the line did.
    port = r.port.stats()
    assert port.faults["corrupted_bytes"] > 0 and port.faults["dropped_bytes"] > 0
    assert stats.crc_errors > 0 and stats.sequence_gaps > 0 and stats.bytes_discarded > 0
    assert stats.reconnects >= 3 and stats.errors >= 3 and stats.last_error
    assert stats.triggers_lost == 0 and stats.triggers_delivered == len(fired)
    assert stats.state_transitions["streaming->backoff"] >= 3
