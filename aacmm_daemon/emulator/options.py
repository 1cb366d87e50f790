"""Command-line options of the emulated arm, shared by ``emulate`` and ``serve --emulator``.

Values are parsed here rather than by argparse ``type=`` hooks so that every bad value gives
one line naming the option, and the library caller gets a typed ``EmulatorOptionError``.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

from aacmm_daemon.emulator.arm import DEFAULT_COUNTS_PER_REV, ArmConfigError, EmulatedArm
from aacmm_daemon.emulator.clock import TimeSource
from aacmm_daemon.emulator.faults import FaultConfigError, Faults
from aacmm_daemon.emulator.motion import JOINTS, MotionError
from aacmm_daemon.emulator.temperature import TemperatureProfile, TemperatureProfileError
from aacmm_daemon.kinematics import ParameterSet, ParameterSetError, paper_truth

DEFAULT_RATE_HZ = 1000


class EmulatorOptionError(ValueError):
    """A bad emulator option; the message names the option and what is wrong."""


@dataclass(frozen=True)
class EmulatorOptions:
    """The options that are not part of the arm or the faults themselves."""

    rate_hz: int
    link: Path | None
    trigger_every_s: float | None
    pose: tuple[float, ...] | None
    seed: int


class EmulatorSetup(NamedTuple):
    arm: EmulatedArm
    faults: Faults
    options: EmulatorOptions


def add_emulator_arguments(parser: argparse.ArgumentParser | Any) -> None:
    """Add the emulator options to a parser (or an argument group of one)."""
    add = parser.add_argument
    add("--link", metavar="PATH", help="keep this symlink pointing at the current pty")
    add(
        "--rate",
        metavar="HZ",
        default=str(DEFAULT_RATE_HZ),
        help="sample rate: the device's maximum, advertised in IDENTIFY (default 1000)",
    )
    add("--seed", metavar="N", default="0", help="seed of every random draw (default 0)")
    add("--pose", metavar="Q1,...,Q6", help="hold this pose (degrees) instead of moving")
    add("--speed", metavar="FACTOR", default="1", help="trajectory speed factor (default 1)")
    add("--trigger-every", metavar="S", help="fire the probe trigger every S seconds")
    add("--corrupt-rate", metavar="P", default="0", help="probability of a bit flip per byte")
    add("--drop-rate", metavar="P", default="0", help="probability of losing a byte")
    add("--garbage-rate", metavar="R", default="0", help="random garbage bursts per second")
    add("--stall-rate", metavar="R", default="0", help="output stalls per second")
    add("--stall-duration", metavar="S", default="0.2", help="length of a stall (default 0.2)")
    add("--disconnect-every", metavar="S", help="unplug and replug the pty every S seconds")
    add(
        "--truth",
        metavar="P.json",
        help="true geometry, with any error-model blocks and the joint stops "
        "(joint_ranges_deg; default: nominal + Table 2 errors, every joint turning freely)",
    )
    add(
        "--temperature",
        metavar="PROFILE",
        help="the arm's temperature on its device clock: C, ramp:FROM:TO:SECONDS or "
        "warmup:FROM:TO:TIME_CONSTANT_S; sent as TEMPERATURE messages (protocol 1.1) and "
        "expanding the truth through its thermal block (default: a carbon-fibre arm's)",
    )
    add(
        "--counts-per-rev",
        metavar="N",
        default=str(DEFAULT_COUNTS_PER_REV),
        help="encoder resolution of every joint (default 16777216)",
    )
    add("--encoder-noise", metavar="COUNTS", default="0", help="encoder noise sigma (counts)")
    add("--reference-noise", metavar="MM", default="0", help="reference instrument sigma (mm)")
    add("--clock-drift", metavar="PPM", default="0", help="device clock drift (ppm)")
    add("--serial-number", metavar="TEXT", help="serial number reported by IDENTIFY")
    add(
        "--protocol-version",
        metavar="MAJOR.MINOR",
        help="protocol version to claim (to test a host's version check)",
    )


def _number(option: str, text: str, *, kind: type = float) -> Any:
    try:
        value = kind(text)
    except (TypeError, ValueError):
        noun = "an integer" if kind is int else "a number"
        raise EmulatorOptionError(f"{option}: expected {noun}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise EmulatorOptionError(f"{option}: must be finite, got {text!r}")
    return value


def _positive(option: str, text: str | None, kind: type = float) -> Any:
    if text is None:
        return None
    value = _number(option, text, kind=kind)
    if value <= 0:
        raise EmulatorOptionError(f"{option}: must be greater than 0, got {text}")
    return value


def _non_negative(option: str, text: str) -> float:
    value = _number(option, text)
    if value < 0:
        raise EmulatorOptionError(f"{option}: must be 0 or more, got {text}")
    return value


def _probability(option: str, text: str) -> float:
    value = _number(option, text)
    if not 0.0 <= value <= 1.0:
        raise EmulatorOptionError(f"{option}: a probability must be within [0, 1], got {text}")
    return value


def _pose(text: str | None) -> tuple[float, ...] | None:
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != JOINTS:
        raise EmulatorOptionError(
            f"--pose: expected {JOINTS} comma-separated angles in degrees, got {text!r}"
        )
    return tuple(_number("--pose", p) for p in parts)


def _truth(text: str | None) -> ParameterSet:
    if text is None:
        return paper_truth()
    path = Path(text)
    try:
        return ParameterSet.from_json(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise EmulatorOptionError(f"--truth: file {path} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise EmulatorOptionError(f"--truth: cannot read {path}: {exc}") from None
    except ParameterSetError as exc:
        raise EmulatorOptionError(f"--truth: {path} is not a parameter set: {exc}") from None


def _version(text: str | None) -> tuple[int, int] | None:
    if text is None:
        return None
    major, dot, minor = text.partition(".")
    if not dot or not major.isdigit() or not minor.isdigit():
        raise EmulatorOptionError(f"--protocol-version: expected MAJOR.MINOR, got {text!r}")
    return int(major), int(minor)


def emulator_from_args(
    args: argparse.Namespace, *, time_source: TimeSource = time.monotonic
) -> EmulatorSetup:
    """Build the arm (already holding its pose or following its trajectory) and the faults."""
    rate = _positive("--rate", args.rate, int)
    if rate > 0xFFFF:
        raise EmulatorOptionError(f"--rate: at most 65535 Hz, got {rate}")
    seed = _number("--seed", args.seed, kind=int)
    if seed < 0:
        raise EmulatorOptionError(f"--seed: must be 0 or more, got {seed}")
    pose = _pose(args.pose)
    speed = _positive("--speed", args.speed)
    options = EmulatorOptions(
        rate_hz=rate,
        link=None if args.link is None else Path(args.link),
        trigger_every_s=_positive("--trigger-every", args.trigger_every),
        pose=pose,
        seed=seed,
    )
    try:
        faults = Faults(
            corrupt_rate=_probability("--corrupt-rate", args.corrupt_rate),
            drop_rate=_probability("--drop-rate", args.drop_rate),
            garbage_per_s=_non_negative("--garbage-rate", args.garbage_rate),
            stall_per_s=_non_negative("--stall-rate", args.stall_rate),
            stall_s=_positive("--stall-duration", args.stall_duration),
            disconnect_every_s=_positive("--disconnect-every", args.disconnect_every),
            seed=seed,
        )
        extra: dict[str, Any] = {}
        version = _version(args.protocol_version)
        if version is not None:
            extra["protocol_version"] = version
        profile = getattr(args, "temperature", None)
        arm = EmulatedArm(
            _truth(args.truth),
            temperature=None if profile is None else TemperatureProfile.parse(profile),
            seed=seed,
            counts_per_rev=_positive("--counts-per-rev", args.counts_per_rev, int),
            clock_drift_ppm=_number("--clock-drift", args.clock_drift),
            time_source=time_source,
            encoder_noise_counts=_non_negative("--encoder-noise", args.encoder_noise),
            reference_noise_mm=_non_negative("--reference-noise", args.reference_noise),
            serial=args.serial_number,
            max_rate_hz=rate,
            **extra,
        )
    except (ArmConfigError, FaultConfigError, TemperatureProfileError) as exc:
        raise EmulatorOptionError(str(exc)) from None
    if pose is None:
        arm.follow_trajectory(speed=speed)
    else:
        try:
            arm.set_pose(pose, where="--pose")
        except MotionError as exc:
            raise EmulatorOptionError(str(exc)) from None
    return EmulatorSetup(arm, faults, options)
