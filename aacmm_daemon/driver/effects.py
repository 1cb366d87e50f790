"""What the host protocol core asks its I/O loop to do: the actions out of `HostProtocol`.

The core (protocol.py) has no port, thread or clock; every call returns a list of these, in
the order they must be carried out. Order matters for one rule above all: a `Contact` comes
before any `TriggerReady` of its boot, so first contact is durable before an event of that
boot is judged owned (SPEC section 11.2).
"""

from __future__ import annotations

from dataclasses import dataclass

from aacmm_daemon.driver.errors import LinkError
from aacmm_daemon.driver.points import ButtonChange, PointBatch, TriggerEvent
from aacmm_daemon.driver.statistics import LinkState


@dataclass(frozen=True, slots=True)
class Write:
    """Bytes for the port (whole frames)."""

    data: bytes


@dataclass(frozen=True, slots=True)
class PointsReady:
    batch: PointBatch


@dataclass(frozen=True, slots=True)
class TriggerReady:
    """A probe trigger owned and not yet delivered: persist it, then announce it."""

    event: TriggerEvent


@dataclass(frozen=True, slots=True)
class ButtonReady:
    change: ButtonChange


@dataclass(frozen=True, slots=True)
class StateChanged:
    """HANDSHAKE, STREAMING or IDLE: where the connection is now."""

    state: LinkState


@dataclass(frozen=True, slots=True)
class Contact:
    """First contact with a boot at device clock ``t0_ticks``: make it durable now."""

    serial: str
    boot_id: int
    t0_ticks: int


@dataclass(frozen=True, slots=True)
class Trouble:
    """Something to record (logged, counted, shown) that does not end the connection."""

    error: LinkError
    level: int


@dataclass(frozen=True, slots=True)
class LinkFailed:
    """The connection is over (stale, refused, incompatible): close the port, back off."""

    error: LinkError


Effect = (
    Write | PointsReady | TriggerReady | ButtonReady | StateChanged | Contact | Trouble | LinkFailed
)
