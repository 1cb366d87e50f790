"""The emulated arm in a process of its own (what `serve --emulator` runs): a real child on a
real pty, read through pyserial, and its control channel."""

from __future__ import annotations

import os
import pickle
import signal
import subprocess
import sys
import textwrap
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest
from waiting import wait_for

from aacmm_daemon.emulator import (
    ArmConfigError,
    ArmProcess,
    EmulatedArm,
    EmulatorProcessError,
    Faults,
    MotionError,
)
from aacmm_daemon.emulator.options import EmulatorOptions, EmulatorSetup
from firmware_protocol import Identify, IdentifyReply, ProbeEvent

if TYPE_CHECKING:
    from conftest import PtyHost

POSE = (5.0, -15.0, 25.0, -35.0, 45.0, -55.0)
CPR = 1 << 24
START_S = 60.0


def setup_for(arm: EmulatedArm, trigger_every_s: float | None = None) -> EmulatorSetup:
    options = EmulatorOptions(
        rate_hz=1000, link=None, trigger_every_s=trigger_every_s, pose=POSE, seed=arm.seed
    )
    return EmulatorSetup(arm, Faults(), options)


@pytest.fixture
def arm() -> EmulatedArm:
    arm = EmulatedArm(seed=7, serial="EMU-CHILD")
    arm.set_pose(POSE)
    return arm


@pytest.fixture
def child(arm: EmulatedArm, tmp_path: Path) -> Iterator[ArmProcess]:
    process = ArmProcess(setup_for(arm), tmp_path / "arm", log_level="WARNING")
    process.start(START_S)
    yield process
    process.stop()


def test_a_copy_for_another_process_is_the_same_boot_on_the_same_path() -> None:
    arm = EmulatedArm(seed=3)
    arm.follow_trajectory()
    arm.trigger()
    copy = pickle.loads(pickle.dumps(arm))
    assert (copy.boot_id, copy.serial, copy.last_event_id) == (arm.boot_id, arm.serial, 1)
    instants = arm.now() + np.linspace(0.0, 30.0, 7)
    for t in instants:
        np.testing.assert_array_equal(copy.q_deg_at(t), arm.q_deg_at(t))
    assert copy.device_ticks(instants[-1]) == arm.device_ticks(instants[-1])
    assert copy.trigger() == 2  # a lock of its own works; the ids go on from the original's


def test_the_child_serves_the_same_arm_on_the_pty_and_obeys_its_controls(
    arm: EmulatedArm,
    child: ArmProcess,
    tmp_path: Path,
    open_host: Callable[[str], PtyHost],
    frames_of: Callable[[list, type], list],
) -> None:
    assert child.running and child.path is not None
    assert os.path.realpath(tmp_path / "arm") == child.path
    host = open_host(str(tmp_path / "arm"))
    (reply,) = frames_of(host.command(Identify(), timeout=10.0), IdentifyReply)
    assert (reply.serial, reply.boot_id) == ("EMU-CHILD", arm.boot_id)
    assert (child.serial, child.seed) == ("EMU-CHILD", 7)

    np.testing.assert_allclose(child.q_deg(), POSE)
    assert child.trigger() == 1
    wait_for(lambda: host.read(0.05) or frames_of(host.frames, ProbeEvent), 20.0, "the probe event")
    (event,) = frames_of(host.frames, ProbeEvent)
    assert event.event_id == 1
    assert list(event.counts) == [round(q / 360 * CPR) % CPR for q in POSE]

    moved = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    child.set_pose(moved)
    np.testing.assert_allclose(child.q_deg(), moved)
    arm.set_pose(moved)  # the test's copy: the same geometry, without reference noise
    np.testing.assert_array_equal(child.true_point(), arm.true_point())
    assert child.truth == arm.truth


def test_the_arms_own_errors_come_back_as_they_are(child: ArmProcess) -> None:
    with pytest.raises(MotionError):
        child.set_pose([1, 2, 3, 4, 5])
    with pytest.raises(ArmConfigError, match="buttons 1 and 2"):
        child.press(3)
    child.press(1)  # the channel is still in step after the errors
    np.testing.assert_allclose(child.q_deg(), POSE)


def test_stop_ends_the_child_and_removes_its_link(child: ArmProcess, tmp_path: Path) -> None:
    child.stop()
    assert not child.running
    assert not (tmp_path / "arm").exists()
    with pytest.raises(EmulatorProcessError, match="not running"):
        child.trigger()
    child.stop()  # twice is harmless


def test_a_child_that_died_makes_every_control_a_clear_error(child: ArmProcess) -> None:
    assert child.pid is not None
    os.kill(child.pid, signal.SIGKILL)
    with pytest.raises(EmulatorProcessError, match="has ended"):
        child.trigger()


def test_an_arm_that_does_not_answer_is_ended_not_waited_for_forever(child: ArmProcess) -> None:
    assert child.pid is not None
    os.kill(child.pid, signal.SIGSTOP)  # stuck: it can never answer
    child.control_timeout_s = 0.5
    with pytest.raises(EmulatorProcessError, match="did not answer"):
        child.trigger()
    assert not child.running
    with pytest.raises(EmulatorProcessError, match="not running"):
        child.q_deg()


def test_a_pty_that_cannot_be_made_is_a_clear_start_error(arm: EmulatedArm, tmp_path: Path) -> None:
    process = ArmProcess(setup_for(arm), tmp_path / "missing" / "arm", log_level="WARNING")
    with pytest.raises(EmulatorProcessError, match="cannot open a pty for the emulated arm"):
        process.start(START_S)
    assert not process.running


def test_an_arm_that_cannot_leave_this_process_is_a_clear_start_error(tmp_path: Path) -> None:
    arm = EmulatedArm(time_source=lambda: 1000.0)  # a test's clock cannot cross processes
    process = ArmProcess(setup_for(arm), tmp_path / "arm")
    with pytest.raises(EmulatorProcessError, match="cannot be handed to a process of its own"):
        process.start(START_S)
    assert not process.running and not (tmp_path / "arm").exists()


def test_the_arm_ends_with_its_daemon_even_on_kill_9(tmp_path: Path) -> None:
    """The child's end of the channel reads end-of-file when its parent dies in any way; it
    removes its link and the scratch directory made for it. The
    parent is a plain script without an `if __name__ == "__main__"` guard, which a child of
    multiprocessing's spawn would run again."""
    script = tmp_path / "parent.py"
    script.write_text(
        textwrap.dedent(
            f"""
            import sys
            from pathlib import Path
            from aacmm_daemon.emulator import EmulatedArm, Faults
            from aacmm_daemon.emulator.options import EmulatorOptions, EmulatorSetup
            from aacmm_daemon.emulator.process import ArmProcess

            arm = EmulatedArm(seed=1)
            setup = EmulatorSetup(arm, Faults(), EmulatorOptions(1000, None, None, None, 1))
            scratch = Path({str(tmp_path)!r}) / "scratch"
            scratch.mkdir()
            child = ArmProcess(setup, scratch / "arm", scratch=scratch)
            child.start({START_S})
            print(child.pid, flush=True)
            sys.stdin.read()
            """
        )
    )
    parent = subprocess.Popen(
        [sys.executable, str(script)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert parent.stdout is not None
        pid = int(parent.stdout.readline())
        assert (tmp_path / "scratch" / "arm").is_symlink()
        parent.kill()
        parent.wait()
        wait_for(lambda: not _alive(pid), 30.0, "the orphaned arm to end")
        assert not (tmp_path / "scratch").exists()  # nor its scratch directory
    finally:
        parent.kill()
        parent.wait()


def _alive(pid: int) -> bool:
    """Whether the process exists and is not a zombie waiting for its (init) parent."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, IndexError):
        return False
    return state != "Z"
