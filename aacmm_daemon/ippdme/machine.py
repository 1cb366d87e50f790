"""What the I++ server needs from the daemon, as plain values: tools, the live pose, hits.

The protocol state machine sees the arm only through `Machine`, so it has no I/O and tests can
give it a fake; the daemon's implementation reads the probe library and the pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol


@dataclass(frozen=True, slots=True)
class Tool:
    """A probe of the library as I++ sees it: its name and ball radius in mm."""

    name: str
    radius_mm: float


@dataclass(frozen=True, slots=True)
class Hit:
    """A probe-tip position in machine coordinates (the arm's base frame), mm, and the unit
    probe direction (from the tip back along the shank, I++'s IJK)."""

    xyz_mm: tuple[float, float, float]
    ijk: tuple[float, float, float]


class MachineError(Exception):
    """The machine could not do what was asked (the message says why)."""


class Machine(Protocol):
    def tools(self) -> list[Tool]:
        """Every tool of the library, by name."""
        ...

    def active_tool(self) -> Tool | None:
        """The tool live points are computed with; None when none is selected."""
        ...

    def change_tool(self, name: str) -> Tool:
        """Make the named tool the active one; KeyError when there is none of that name,
        MachineError when it cannot be done now."""
        ...

    def position(self) -> Hit | None:
        """The latest live point; None while the arm sends none."""
        ...
