"""The emulated arm's temperature over its own device clock: constant, ramp, or warm-up.

Every sensor reads the profile (one per joint, as SPEC's TEMPERATURE message carries them);
the true geometry expands with it through the truth's thermal block. Time is the device
clock's seconds since boot, never the wall clock, so a test with a fake time source knows the
temperature of every sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

from aacmm_daemon.kinematics import ForwardModel, ParameterSet
from aacmm_daemon.kinematics.error_scenarios import thermal_block
from aacmm_daemon.kinematics.thermal import at_temperatures
from firmware_protocol import (
    TEMPERATURE_SINCE_MINOR,
    Ack,
    Message,
    MessageType,
    Nak,
    NakError,
    Temperature,
)
from firmware_protocol.messages import TEMPERATURE_SENSORS

if TYPE_CHECKING:
    from aacmm_daemon.emulator.arm import EmulatedArm

KINDS = ("constant", "ramp", "warmup")
MIN_INTERVAL_MS, MAX_INTERVAL_MS = 100, 60_000
SENSORS = 6


class TemperatureProfileError(ValueError):
    """A --temperature option that describes no profile."""


@dataclass(frozen=True)
class TemperatureProfile:
    """`start_c` at boot to `end_c`: at once (constant), linearly over `duration_s` (ramp),
    or exponentially with time constant `duration_s` (warm-up of a powered arm)."""

    kind: str
    start_c: float
    end_c: float
    duration_s: float = 0.0
    sensors: int = SENSORS

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise TemperatureProfileError(f"profile kind must be one of {', '.join(KINDS)}")
        for value in (self.start_c, self.end_c):
            if not -40.0 <= value <= 85.0:
                raise TemperatureProfileError(f"temperatures must be -40..85 °C, got {value}")
        if self.kind != "constant" and not (math.isfinite(self.duration_s) and self.duration_s > 0):
            raise TemperatureProfileError(f"a {self.kind} needs a positive duration in seconds")
        if not 1 <= self.sensors <= 16:
            raise TemperatureProfileError("1..16 sensors")

    @classmethod
    def parse(cls, text: str) -> TemperatureProfile:
        """'25', 'constant:25', 'ramp:20:30:600' (°C, °C, s), 'warmup:20:28:900' (τ in s)."""
        parts = text.split(":")
        try:
            if len(parts) == 1:
                return cls("constant", float(parts[0]), float(parts[0]))
            if parts[0] == "constant" and len(parts) == 2:
                return cls("constant", float(parts[1]), float(parts[1]))
            if parts[0] in ("ramp", "warmup") and len(parts) == 4:
                return cls(parts[0], float(parts[1]), float(parts[2]), float(parts[3]))
        except ValueError:
            pass
        raise TemperatureProfileError(
            f"--temperature {text!r}: expected C, constant:C, ramp:FROM:TO:SECONDS or "
            "warmup:FROM:TO:TIME_CONSTANT_S"
        )

    def at(self, seconds: float) -> float:
        """°C at `seconds` of device time since boot."""
        t = max(0.0, seconds)
        if self.kind == "constant":
            return self.end_c
        if self.kind == "ramp":
            return self.start_c + (self.end_c - self.start_c) * min(1.0, t / self.duration_s)
        return self.end_c - (self.end_c - self.start_c) * math.exp(-t / self.duration_s)

    def readings(self, seconds: float) -> tuple[float, ...]:
        return (self.at(seconds),) * self.sensors


class WarmTruth:
    """A true geometry under a profile: its forward model at each temperature, cached."""

    def __init__(self, truth: ParameterSet, profile: TemperatureProfile) -> None:
        if truth.terms.thermal is None:  # a carbon-fibre arm's CTEs
            truth = replace(truth, terms=replace(truth.terms, thermal=thermal_block()))
        self.truth = truth
        self.profile = profile
        self._models: dict[tuple[float, ...], ForwardModel] = {}

    def readings(self, seconds: float) -> tuple[float, ...]:
        return self.profile.readings(seconds)

    def model(self, readings: tuple[float, ...]) -> ForwardModel:
        """Cached per 0.1 mK: a ramp rebuilds it a few thousand times, not per sample."""
        key = tuple(round(v, 4) for v in readings)
        model = self._models.get(key)
        if model is None:
            if len(self._models) > 256:
                self._models.clear()
            model = self._models[key] = ForwardModel(at_temperatures(self.truth, readings))
        return model


class TemperatureReporter:
    """SPEC section 19 on the device side: the reporting period and the next report due."""

    def __init__(self) -> None:
        self.period_s = 0.0
        self.next_s = 0.0

    def command(self, arm: EmulatedArm, seq: int, interval_ms: int, now: float) -> list[Message]:
        """The answer to SET_TEMPERATURE_REPORTS: a NAK, or ACK and the current readings."""
        kind = int(MessageType.SET_TEMPERATURE_REPORTS)
        if arm.protocol_version[1] < TEMPERATURE_SINCE_MINOR:
            return [Nak(seq, kind, int(NakError.UNKNOWN_COMMAND))]  # a 1.0 device
        if interval_ms and not MIN_INTERVAL_MS <= interval_ms <= MAX_INTERVAL_MS:
            return [Nak(seq, kind, int(NakError.BAD_ARGUMENT))]
        if arm.temperature is None:
            return [Nak(seq, kind, int(NakError.NOT_ALLOWED))]
        self.period_s = interval_ms / 1000.0
        self.next_s = now + self.period_s
        return [Ack(seq, kind), *([self.report(arm, now)] if interval_ms else [])]

    @staticmethod
    def report(arm: EmulatedArm, now: float) -> Temperature:
        centi = [round(v * 100.0) for v in arm.temperatures_c(now) or ()]
        slots = tuple(centi + [0] * (TEMPERATURE_SENSORS - len(centi)))
        return Temperature(
            arm.device_ticks(now) & 0xFFFFFFFF, len(centi), (1 << len(centi)) - 1, slots
        )

    @property
    def next_due(self) -> float | None:
        return self.next_s if self.period_s else None

    def due(self, now: float) -> bool:
        """Whether a report is due at `now` (and the schedule moves past it)."""
        if not self.period_s or now < self.next_s:
            return False
        while self.next_s <= now:
            self.next_s += self.period_s
        return True
