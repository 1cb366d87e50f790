"""Link state names, the statistics snapshot the API shows, and the frame-rate meter."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from enum import StrEnum
from typing import Any


class LinkState(StrEnum):
    """Where the link's state machine is; the value is what the API shows."""

    DISCONNECTED = "disconnected"
    CONNECTING = "connecting"
    HANDSHAKE = "handshake"
    STREAMING = "streaming"
    IDLE = "idle"
    """Connected, but the arm does not stream (a fault): PINGs keep the link checked."""
    BACKOFF = "backoff"
    INCOMPATIBLE = "incompatible"


@dataclass(slots=True)
class Counters:
    """Counts that outlive a connection (the link keeps one set for its lifetime)."""

    points_computed: int = 0
    samples_received: int = 0
    """SAMPLE frames decoded, placed in time or not: what ``frame_rate_hz`` counts."""
    encoder_error_frames: int = 0
    triggers_rejected: int = 0
    samples_ignored: int = 0
    device_overruns: int = 0
    clock_failures: int = 0


@dataclass(frozen=True)
class LinkStats:
    """A snapshot of the link; counters accumulate over every connection since start().

    ``clock_offset_us`` is host unix time minus device time since boot, both in µs, now;
    ``clock_drift_ppm`` is how much faster the device clock runs than the host's;
    ``clock_rtt_us`` is the best GET_CLOCK round trip among the pairs the fit keeps;
    ``device_error_code`` is the arm's STATUS fault code (0: none); ``stale_timeout_s`` the
    silence after which the link is stale, at least the protocol's limit for the rate.
    """

    state: str
    connected: bool
    firmware: str | None
    protocol_version: str | None
    serial: str | None
    boot_id: int | None
    frames_received: int
    bytes_received: int
    crc_errors: int
    length_errors: int
    bytes_discarded: int
    unknown_types: int
    sequence_gaps: int
    reconnects: int
    frame_rate_hz: float
    encoder_error_frames: int
    points_computed: int
    triggers_delivered: int
    triggers_lost: int
    triggers_rejected: int
    duplicate_events: int
    pending_triggers: int
    sink_failures: int
    subscriber_drops: int
    device_overruns: int
    last_error: str | None
    errors: int
    clock_offset_us: float | None
    clock_drift_ppm: float | None
    clock_rtt_us: float | None
    device_error_code: int
    stale_timeout_s: float
    command_retries: int
    state_transitions: dict[str, int] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(slots=True)
class DecoderTotals:
    """Decoder counters summed over finished connections (each has its own decoder)."""

    frames: int = 0
    bytes_received: int = 0
    crc_errors: int = 0
    length_errors: int = 0
    bytes_discarded: int = 0
    unknown_types: int = 0
    sequence_gaps: int = 0

    def add(self, stats: Any) -> None:
        for name in self.__slots__:
            setattr(self, name, getattr(self, name) + getattr(stats, name))

    def plus(self, stats: Any | None) -> DecoderTotals:
        total = DecoderTotals(*(getattr(self, name) for name in self.__slots__))
        if stats is not None:
            total.add(stats)
        return total


class FrameRateMeter:
    """SAMPLE frames per second (not STATUS, answers or events: the stream's own rate),
    exponentially smoothed with a one-second time constant."""

    def __init__(self, tau_s: float = 1.0, period_s: float = 0.25) -> None:
        self.tau_s = tau_s
        self.period_s = period_s
        self.rate_hz = 0.0
        self._t: float | None = None
        self._frames = 0
        self._primed = False

    def reset(self) -> None:
        self.rate_hz = 0.0
        self._t = None
        self._primed = False

    def due(self, now: float) -> bool:
        return self._t is None or now - self._t >= self.period_s

    def update(self, now: float, frames: int) -> None:
        """``frames`` is a running total; the rate is refreshed at most every ``period_s``."""
        if self._t is None:
            self._t, self._frames = now, frames
            return
        dt = now - self._t
        if dt < self.period_s:
            return
        instant = (frames - self._frames) / dt
        if self._primed:
            self.rate_hz += (1.0 - math.exp(-dt / self.tau_s)) * (instant - self.rate_hz)
        else:
            self.rate_hz, self._primed = instant, True
        self._t, self._frames = now, frames
