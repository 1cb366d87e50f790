"""EmulatedArm: clock, encoders, motion, reference instrument, trigger latching, event ring."""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from waiting import wait_for as poll

from aacmm_daemon.emulator import (
    ArmConfigError,
    ButtonEdge,
    DeviceClock,
    EmulatedArm,
    EventIdsExhaustedError,
    LatchedProbe,
    MotionError,
    TriggerTimer,
)
from aacmm_daemon.emulator.motion import TRAJECTORY_AMPLITUDE_DEG, TRAJECTORY_CENTRE_DEG
from aacmm_daemon.kinematics import ParameterSet, paper_truth, probe_points

if TYPE_CHECKING:
    from conftest import FakeClock

POSE = [12.5, -33.0, 170.25, -179.9, 45.0, 359.0]


@pytest.fixture
def arm(clock: FakeClock) -> EmulatedArm:
    return EmulatedArm(time_source=clock, seed=7)


@settings(max_examples=200, deadline=None)
@given(
    ticks=st.integers(0, 2**40),
    drift=st.floats(-200, 200),
    offset=st.integers(0, 2**36),
    boot=st.floats(0, 1e7),
)
def test_clock_inverse_is_exact(ticks: int, drift: float, offset: int, boot: float) -> None:
    clock = DeviceClock(drift_ppm=drift, offset_ticks=offset, time_source=lambda: boot)
    t = offset + ticks
    assert clock.device_ticks(clock.host_time(t)) == t


def test_clock_drift_and_offset_scale_device_time(clock: FakeClock) -> None:
    device = DeviceClock(1_000_000, drift_ppm=100.0, offset_ticks=5_000, time_source=clock)
    assert device.ticks_now() == 5_000
    clock.advance(10.0)
    assert device.ticks_now() == 5_000 + 10_001_000


def test_held_pose_counts_are_exact(arm: EmulatedArm, clock: FakeClock) -> None:
    arm.set_pose(POSE)
    cpr = 1 << 24
    expected = [round(q / 360 * cpr) % cpr for q in POSE]
    counts, flags = arm.sample(np.array([0, 1000, 2000]))
    assert counts.tolist() == [expected] * 3
    assert flags == 0
    clock.advance(3.0)
    assert arm.q_deg().tolist() == POSE


def test_counts_per_rev_per_joint(clock: FakeClock) -> None:
    cpr = (4096, 8192, 1 << 20, 3600, 36000, 1 << 24)
    arm = EmulatedArm(counts_per_rev=cpr, time_source=clock)
    arm.set_pose(POSE)
    counts, _ = arm.sample(np.array([0]))
    assert counts[0].tolist() == [round(q / 360 * c) % c for q, c in zip(POSE, cpr, strict=True)]


def test_encoder_noise_is_opt_in_seeded_and_small(clock: FakeClock) -> None:
    draws = []
    for _ in range(2):
        arm = EmulatedArm(time_source=clock, seed=3, encoder_noise_counts=2.0)
        arm.set_pose(POSE)
        draws.append(arm.sample(np.arange(2000))[0])
    assert np.array_equal(draws[0], draws[1])
    exact = EmulatedArm(time_source=clock).counts_for(np.array(POSE))
    error = (draws[0] - exact + (1 << 23)) % (1 << 24) - (1 << 23)
    assert 1.8 < error.std() < 2.2


def test_true_point_is_the_forward_kinematics_of_the_truth(arm: EmulatedArm) -> None:
    arm.set_pose(POSE)
    assert arm.truth == paper_truth()
    np.testing.assert_allclose(arm.true_point(), probe_points(paper_truth(), [POSE])[0], atol=1e-9)


def test_reference_noise_is_seeded_jitter(clock: FakeClock) -> None:
    arms = [EmulatedArm(time_source=clock, seed=11, reference_noise_mm=0.01) for _ in range(2)]
    for a in arms:
        a.set_pose(POSE)
    first = np.array([arms[0].true_point() for _ in range(500)])
    second = np.array([arms[1].true_point() for _ in range(500)])
    assert np.array_equal(first, second)
    exact = probe_points(paper_truth(), [POSE])[0]
    assert 0.008 < (first - exact).std() < 0.012


def test_custom_truth_is_used(clock: FakeClock) -> None:
    truth = ParameterSet.nominal()
    arm = EmulatedArm(truth, time_source=clock)
    arm.set_pose(POSE)
    np.testing.assert_allclose(arm.true_point(), probe_points(truth, [POSE])[0], atol=1e-9)


def test_trajectory_is_smooth_seeded_and_inside_the_envelope(
    arm: EmulatedArm, clock: FakeClock
) -> None:
    arm.follow_trajectory(5)
    t = clock.t + np.arange(0, 120, 0.001)
    q = arm.motion.at_many(t)
    assert np.all(np.abs(q - TRAJECTORY_CENTRE_DEG) <= TRAJECTORY_AMPLITUDE_DEG + 1e-9)
    step = np.abs(np.diff(q, axis=0)).max()
    assert 0 < step < 0.2  # degrees per ms: a hand-guided arm, no jumps
    assert np.ptp(q, axis=0).min() > 10  # every joint really moves
    other = EmulatedArm(time_source=clock, seed=7)
    other.follow_trajectory(5)
    assert np.array_equal(other.motion.at_many(t[:100]), q[:100])


def test_play_poses_holds_each_pose_then_the_last(arm: EmulatedArm, clock: FakeClock) -> None:
    poses = [[0.0] * 6, [10.0] * 6, [20.0] * 6]
    schedule = arm.play_poses(poses, dwell_s=2.0)
    start = clock.t
    assert arm.q_deg_at(start + 1.0).tolist() == poses[0]
    assert arm.q_deg_at(start + 3.0).tolist() == poses[1]
    assert arm.q_deg_at(start + 100.0).tolist() == poses[2]
    assert schedule.index_at(start + 4.5) == 2
    assert schedule.end == pytest.approx(start + 6.0)


def test_play_poses_glides_between_poses(arm: EmulatedArm, clock: FakeClock) -> None:
    start = clock.t
    arm.play_poses([[0.0] * 6, [10.0] * 6], dwell_s=1.0, move_s=1.0)
    assert arm.q_deg_at(start + 1.5).tolist() == pytest.approx([5.0] * 6)
    assert arm.q_deg_at(start + 2.0).tolist() == pytest.approx([10.0] * 6)


def test_bad_poses_are_refused(arm: EmulatedArm) -> None:
    with pytest.raises(MotionError, match="6 joint angles"):
        arm.set_pose([1, 2, 3])
    with pytest.raises(MotionError, match="finite"):
        arm.set_pose([0, 0, 0, 0, 0, float("nan")])
    with pytest.raises(MotionError, match="at least one pose"):
        arm.play_poses([], dwell_s=1)


def test_trigger_latches_the_pose_at_the_trigger_instant(
    arm: EmulatedArm, clock: FakeClock
) -> None:
    arm.follow_trajectory(2)
    clock.advance(3.0004)
    instant = clock.t
    event_id = arm.trigger()
    (event,) = arm.take_pending()
    assert isinstance(event, LatchedProbe) and event.event_id == event_id == 1
    assert event.ticks == arm.device_ticks(instant)
    assert list(event.counts) == arm.counts_for(arm.q_deg_at(instant)).tolist()
    next_sample_ticks = (event.ticks // 1000 + 1) * 1000
    next_sample, _ = arm.sample(np.array([next_sample_ticks]))
    assert list(event.counts) != next_sample[0].tolist()  # the arm moved on meanwhile


def test_trigger_at_an_explicit_instant_and_ids_count_up(arm: EmulatedArm) -> None:
    arm.follow_trajectory(2)
    at = arm.now() + 1.25
    assert [arm.trigger(at), arm.trigger(), arm.trigger()] == [1, 2, 3]
    first = arm.take_pending()[0]
    assert first.host_time == at
    assert np.allclose(first.q_deg, arm.q_deg_at(at))


def test_event_ring_keeps_the_newest_and_reports_gone_ids(clock: FakeClock) -> None:
    arm = EmulatedArm(time_source=clock, event_ring_size=4)
    for _ in range(10):
        arm.trigger()
    held, gone = arm.held_events(7, 10)
    assert [e.event_id for e in held] == [7, 8, 9, 10] and not gone
    held, gone = arm.held_events(5, 3)
    assert [e.event_id for e in held] == [7] and gone
    assert arm.held_events(11, 100) == ([], False)  # not issued yet: not an error
    assert arm.held_events(1, 0) == ([], False)


def test_buttons_queue_edges_and_show_in_flags(arm: EmulatedArm) -> None:
    arm.press(1)
    arm.press(1)
    arm.press(2)
    arm.release(1)
    edges = arm.take_pending()
    assert [(e.buttons, e.changed) for e in edges if isinstance(e, ButtonEdge)] == [
        (1, 1),
        (3, 2),
        (2, 1),
    ]
    assert arm.sample(np.array([0]))[1] == 0x0004
    with pytest.raises(ArmConfigError, match="buttons 1 and 2"):
        arm.press(3)


def test_encoder_errors_set_flag_bits(arm: EmulatedArm) -> None:
    arm.set_encoder_error(1)
    arm.set_encoder_error(6)
    assert arm.sample(np.array([0]))[1] == (1 << 8) | (1 << 13)
    arm.set_encoder_error(1, active=False)
    assert arm.encoder_error_mask == 0b100000
    with pytest.raises(ArmConfigError, match="joints"):
        arm.set_encoder_error(7)


def test_every_arm_is_a_new_boot_unless_told(clock: FakeClock) -> None:
    ids = {EmulatedArm(time_source=clock, seed=1).boot_id for _ in range(5)}
    assert len(ids) == 5
    assert EmulatedArm(time_source=clock, boot_id=42).boot_id == 42


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"counts_per_rev": 0}, "counts per revolution"),
        ({"counts_per_rev": (1 << 24,) * 5}, "counts per revolution"),
        ({"serial": "X" * 17}, "serial number"),
        ({"max_rate_hz": 0}, "maximum rate"),
        ({"encoder_noise_counts": -1.0}, "encoder noise"),
        ({"clock_hz": 0}, "clock frequency"),
        ({"protocol_version": (256, 0)}, "version"),
        ({"clock_hz": 1000, "max_rate_hz": 1001}, "shorter than one tick"),
        ({"last_event_id": 2**32}, "last event id"),
        ({"last_event_id": -1}, "last event id"),
    ],
)
def test_impossible_settings_are_refused(kwargs: dict, match: str, clock: FakeClock) -> None:
    with pytest.raises(ArmConfigError, match=match):
        EmulatedArm(time_source=clock, **kwargs)


def test_periodic_triggers_stop_with_a_clear_error_when_ids_run_out(
    caplog: pytest.LogCaptureFixture,
) -> None:
    arm = EmulatedArm(seed=1, last_event_id=2**32 - 3)
    fired: list[int] = []
    with caplog.at_level(logging.ERROR, logger="aacmm_daemon.emulator"):
        timer = TriggerTimer(arm, 0.005, on_trigger=fired.append).start()
        poll(lambda: not timer.running, 30.0, "the trigger timer to stop at the last id")
        timer.stop()
    assert fired == [2**32 - 2, 2**32 - 1]
    assert "restart the emulator" in caplog.text
    with pytest.raises(EventIdsExhaustedError):
        arm.trigger()
