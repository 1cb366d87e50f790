"""The emulated arm: the device side of the wire protocol, for tests, demos and benchmarks."""

from aacmm_daemon.emulator.arm import ArmConfigError, EmulatedArm, EventIdsExhaustedError
from aacmm_daemon.emulator.clock import DeviceClock
from aacmm_daemon.emulator.device import DeviceEngine, EngineStats
from aacmm_daemon.emulator.events import ArmEvent, ButtonEdge, LatchedProbe
from aacmm_daemon.emulator.faults import FaultConfigError, FaultInjector, Faults
from aacmm_daemon.emulator.motion import HeldPose, MotionError, PoseSequence, SmoothTrajectory
from aacmm_daemon.emulator.port import PortStats, PtyEmulator
from aacmm_daemon.emulator.process import ArmProcess, EmulatorProcessError
from aacmm_daemon.emulator.pty_link import PtyLinkError
from aacmm_daemon.emulator.trigger_timer import TriggerTimer

__all__ = [
    "ArmConfigError",
    "ArmEvent",
    "ArmProcess",
    "ButtonEdge",
    "DeviceClock",
    "DeviceEngine",
    "EmulatedArm",
    "EmulatorProcessError",
    "EngineStats",
    "EventIdsExhaustedError",
    "FaultConfigError",
    "FaultInjector",
    "Faults",
    "HeldPose",
    "LatchedProbe",
    "MotionError",
    "PortStats",
    "PoseSequence",
    "PtyEmulator",
    "PtyLinkError",
    "SmoothTrajectory",
    "TriggerTimer",
]
