"""The numbers of a connection: phases, timeouts, clock-query periods (SPEC sections 9, 14, 16)."""

from __future__ import annotations

import enum
from dataclasses import dataclass

from aacmm_daemon.driver.commands import COMMAND_ATTEMPTS, COMMAND_TIMEOUT_S

CLOCK_BURST = 8
"""GET_CLOCK round trips during the handshake, before the first sample is accepted."""

CLOCK_FAST_S = 0.05
CLOCK_FAST_PERIOD_S = 3.0
CLOCK_INTERVAL_S = 0.9839
"""GET_CLOCK every 50 ms for 3 s after connecting, then about every second; an odd value
(after Klipper) so queries do not beat with other periodic work."""

GAP_SETTLE_S = 0.02
"""After a SEQ gap, wait this long (more gaps may follow) before one RESEND_EVENTS."""


def stale_limit(rate_hz: int) -> float:
    """SPEC section 14: the least stale timeout at a rate, min(max(10 / rate, 0.1 s), 2.5 s)."""
    return min(max(10.0 / rate_hz, 0.1), 2.5)


class Phase(enum.Enum):
    """Where one connection is: the steps of SPEC section 16, then RUNNING, then ENDED."""

    STOPPING = "stopping"
    IDENTIFYING = "identifying"
    SYNCING = "syncing"
    STARTING = "starting"
    RUNNING = "running"
    ENDED = "ended"


@dataclass(frozen=True, slots=True)
class LinkTiming:
    """The numbers of one connection (SPEC sections 6, 9, 14)."""

    rate_hz: int = 1000
    stale_timeout_s: float = 0.5
    """No frame for this long and the link is stale (SPEC section 14); raised to the spec's
    lower limit at slow rates (`stale_limit`)."""
    command_timeout_s: float = COMMAND_TIMEOUT_S
    command_attempts: int = COMMAND_ATTEMPTS
    idle_s: float = 0.02
    """A partial frame with no byte for this long is garbage (the host's T_idle)."""
    upstream_s: float = 0.0
    """How long a CLOCK frame takes to reach the host (its bytes at the line rate)."""
    pace_s: float = 0.004
    """While the arm streams and no command is out, reads are held this long (or until
    `PACE_BYTES`) and decoded as one batch: a batch's fixed numpy cost, paid less often.
    0 decodes every read at once. Keep it well under ``idle_s``."""

    def __post_init__(self) -> None:
        if not 1 <= self.rate_hz <= 0xFFFF:
            raise ValueError(f"stream rate must be 1..65535 Hz, got {self.rate_hz}")
        if self.stale_timeout_s <= 0:
            raise ValueError(f"stale timeout must be positive, got {self.stale_timeout_s}")
        if self.command_timeout_s <= 0 or self.command_attempts < 1:
            raise ValueError(
                f"commands need a positive timeout and at least one attempt, got "
                f"{self.command_timeout_s} s and {self.command_attempts}"
            )


@dataclass(frozen=True, slots=True)
class Reconnect:
    """How long the link waits before it opens the port again."""

    initial_s: float = 0.1
    """After a connection that streamed; doubled after each one that did not."""
    max_s: float = 2.0
    incompatible_s: float = 1.0
    """After a device of another protocol major version: it is identified again this often,
    so a compatible arm plugged in in its place is taken within about a second."""
