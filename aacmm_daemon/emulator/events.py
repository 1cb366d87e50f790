"""What the emulated firmware latches for the host: probe triggers and button edges.

The arm (`arm.py`) records them in its event ring and pending queue; the device engine
(`device.py`) turns them into PROBE_EVENT and BUTTON frames and re-sends held probe events.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class LatchedProbe:
    """A probe trigger as the firmware latched it: counts and full clock at the instant."""

    event_id: int
    ticks: int
    host_time: float
    counts: tuple[int, ...]
    flags: int
    q_deg: tuple[float, ...]


@dataclass(frozen=True, slots=True)
class ButtonEdge:
    ticks: int
    buttons: int
    changed: int


ArmEvent = LatchedProbe | ButtonEdge
