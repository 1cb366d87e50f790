"""The emulated arm's temperature over its own device clock: constant, ramp, or warm-up.

Every sensor reads the profile (one per joint, as SPEC's TEMPERATURE message carries them);
the true geometry expands with it through the truth's thermal block. Time is the device
clock's seconds since boot, never the wall clock, so a test with a fake time source knows the
temperature of every sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

KINDS = ("constant", "ramp", "warmup")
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
