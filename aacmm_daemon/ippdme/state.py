"""What one connection's client has set up: report formats, coordinate systems, tool
properties, the found tool, the user switch and the OnMoveReportE daemons."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

from aacmm_daemon.ippdme import csy as csys
from aacmm_daemon.ippdme.machine import Hit, Machine, Tool
from aacmm_daemon.ippdme.reports import DEFAULT_HIT_REPORT
from aacmm_daemon.ippdme.tooling import ToolProperties

MIN_REPORT_INTERVAL_S = 0.1
"""OnMoveReportE: never more than 10 reports a second (and Time() at least 0.1 s)."""


@dataclass
class MoveDaemon:
    """OnMoveReportE: report the position every `interval_s` or after `distance_mm`."""

    tag: str
    items: tuple[str, ...]
    interval_s: float | None
    distance_mm: float | None
    last_time: float | None = None
    last_xyz: tuple[float, float, float] | None = None
    forced: bool = False

    def due(self, hit: Hit, now: float) -> bool:
        if self.last_time is None or self.last_xyz is None:
            return True
        elapsed = now - self.last_time
        if elapsed < MIN_REPORT_INTERVAL_S:
            return False
        if self.forced or (self.interval_s is not None and elapsed >= self.interval_s):
            return True
        return self.distance_mm is not None and math.dist(hit.xyz_mm, self.last_xyz) > (
            self.distance_mm
        )


@dataclass
class SessionState:
    """What one connection's client has set up; kept across EndSession/StartSession where the
    spec says so (coordinate systems, tool properties)."""

    machine: Machine
    csy: csys.CoordinateSystems = field(default_factory=csys.CoordinateSystems)
    tools: ToolProperties = field(default_factory=ToolProperties)
    hit_report: tuple[str, ...] = DEFAULT_HIT_REPORT
    user_enabled: bool = False
    user_enabled_at: float = 0.0
    found: Tool | None = None
    daemons: dict[str, MoveDaemon] = field(default_factory=dict)
    clock: Callable[[], float] = field(default=lambda: 0.0)
    """Wall clock (unix seconds) for EnableUser: a replayed trigger older than it is not sent."""

    def force_reports(self) -> None:
        """The tool position moved virtually (ChangeTool, SetCoordSystem): report it."""
        for daemon in self.daemons.values():
            daemon.forced = True
