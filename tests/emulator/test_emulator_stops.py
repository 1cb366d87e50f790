"""The emulated arm's joint stops: its true geometry's `joint_ranges_deg`, which nobody can move
it beyond (commanded poses, pose lists, the trajectory, the power-up pose, `--pose`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pytest

from aacmm_daemon.emulator import EmulatedArm, MotionError
from aacmm_daemon.emulator.arm import ArmConfigError
from aacmm_daemon.emulator.motion import (
    TRAJECTORY_AMPLITUDE_DEG,
    TRAJECTORY_CENTRE_DEG,
    SmoothTrajectory,
)
from aacmm_daemon.emulator.options import (
    EmulatorOptionError,
    add_emulator_arguments,
    emulator_from_args,
)
from aacmm_daemon.kinematics import ParameterSet, paper_truth

RANGES = [[-170, 170], [-100, 40], [-150, 150], [10, 200], [0, 300], [-180, 180]]


def truth_with(ranges: list[list[float]]) -> ParameterSet:
    return ParameterSet.from_dict({**paper_truth().to_dict(), "joint_ranges_deg": ranges})


def within(q_deg: np.ndarray, ranges: list[list[float]]) -> bool:
    """Every joint within its range as given (plain degrees, no turns added)."""
    low, high = np.array(ranges, dtype=float).T
    return bool(np.all((q_deg >= low - 1e-9) & (q_deg <= high + 1e-9)))


@pytest.fixture
def arm() -> EmulatedArm:
    return EmulatedArm(truth_with(RANGES), seed=4)


def test_a_pose_within_the_stops_is_held(arm: EmulatedArm) -> None:
    arm.set_pose([0, -50, 0, 100, 250, 90])
    assert arm.q_deg().tolist() == [0, -50, 0, 100, 250, 90]


def test_a_pose_a_turn_from_within_the_stops_reads_alike_and_is_held(arm: EmulatedArm) -> None:
    """Joint 5 at -100 is 260 on the encoder, within [0, 300]: the pose the daemon reads back
    (wrapped to ±180) must be accepted when it is sent back."""
    arm.set_pose([0, -50, 0, 100, -100, 90])
    assert arm.q_deg()[4] == -100


def test_a_pose_beyond_a_stop_is_refused_naming_the_joint_and_its_range(arm: EmulatedArm) -> None:
    arm.set_pose([0, -50, 0, 100, 250, 90])
    with pytest.raises(MotionError, match=r"joint 2 at 60° \(it turns from -100° to 40°\)") as e:
        arm.set_pose([0, 60, 0, 5, 250, 90])
    assert "joint 4 at 5°" in str(e.value) and "joint_ranges_deg" in str(e.value)
    assert arm.q_deg().tolist() == [0, -50, 0, 100, 250, 90]  # still where it was


def test_a_pose_list_beyond_a_stop_is_refused_and_one_within_glides_within(
    arm: EmulatedArm,
) -> None:
    with pytest.raises(MotionError, match="pose 2: beyond the arm's stops: joint 3 at 160°"):
        arm.play_poses([[0, 0, 0, 50, 50, 0], [0, 0, 160, 50, 50, 0]], dwell_s=1.0)
    # Joint 5 at -100 is 260 within [0, 300]: the glide from 50 turns through 150, not 0.
    schedule = arm.play_poses([[0, 0, 0, 50, 50, 0], [0, 0, 0, 50, -100, 0]], 1.0, move_s=2.0)
    path = schedule.at_many(np.linspace(schedule.start, schedule.end + 1.0, 400))
    assert within(path, RANGES)
    assert path[:, 4].max() == 260


def test_the_trajectory_stays_within_the_stops() -> None:
    arm = EmulatedArm(truth_with(RANGES), seed=4)
    arm.follow_trajectory(speed=20.0)
    start = arm.now()
    path = arm.motion.at_many(start + np.linspace(0.0, 3600.0, 20_000))
    assert within(path, RANGES)
    # It still sweeps all of what the stops leave of its envelope, not just a corner of it.
    low, high = np.array(RANGES, dtype=float).T
    centre, amplitude = TRAJECTORY_CENTRE_DEG, TRAJECTORY_AMPLITUDE_DEG
    left = np.minimum(centre + amplitude, high) - np.maximum(centre - amplitude, low)
    assert np.all(path.max(axis=0) - path.min(axis=0) > 0.9 * left)


def test_stops_that_leave_the_sweep_whole_change_no_path() -> None:
    free = EmulatedArm(paper_truth(), seed=4)
    stopped = EmulatedArm(truth_with([[-180, 180]] * 6), seed=4)
    assert free.stops is None and stopped.stops is not None
    instants = np.linspace(0.0, 600.0, 1000)
    plain = SmoothTrajectory(7, 0.0).at_many(instants)
    assert np.array_equal(SmoothTrajectory(7, 0.0, stops=stopped.stops).at_many(instants), plain)


def test_the_power_up_pose_rests_against_a_stop_and_a_given_one_must_be_within() -> None:
    arm = EmulatedArm(truth_with(RANGES), seed=1)
    assert arm.q_deg().tolist() == [0, 0, 0, 10, 0, 0]  # joint 4 cannot be at 0
    with pytest.raises(ArmConfigError, match="initial pose: beyond the arm's stops: joint 4"):
        EmulatedArm(truth_with(RANGES), initial_pose=[0] * 6)


def test_emulate_pose_beyond_the_truths_stops_is_a_clear_option_error(tmp_path: Path) -> None:
    truth = tmp_path / "truth.json"
    truth.write_text(json.dumps(truth_with(RANGES).to_dict()))
    parser = argparse.ArgumentParser()
    add_emulator_arguments(parser)
    with pytest.raises(EmulatorOptionError, match="--pose: beyond the arm's stops: joint 2"):
        emulator_from_args(parser.parse_args(["--truth", str(truth), "--pose", "0,90,0,20,0,0"]))
    arm = emulator_from_args(parser.parse_args(["--truth", str(truth), "--pose", "0,9,0,20,0,0"]))
    assert arm.arm.q_deg().tolist() == [0, 9, 0, 20, 0, 0]
