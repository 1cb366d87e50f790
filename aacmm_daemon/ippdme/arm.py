"""The daemon's `Machine`: the probe library for tools, the pipeline's latest point for the
live position."""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TYPE_CHECKING

from aacmm_daemon.ippdme.machine import Hit, MachineError, Tool
from aacmm_daemon.services.errors import NotFoundError, ServiceError
from aacmm_daemon.store import ConflictError, StoreError

if TYPE_CHECKING:
    from aacmm_daemon.driver import Point, PointPipeline
    from aacmm_daemon.services import ProbeService

ACTIVE_TOOL_TTL_S = 1.0
"""How long the active probe read from the store is trusted while the active parameter set
stays the same (activating a probe changes the set, which is seen at once; only a new ball
diameter of the active probe, same offset, waits for this)."""


def hit_of(point: Point) -> Hit:
    return Hit((point.x_mm, point.y_mm, point.z_mm), tuple(point.ijk))  # type: ignore[arg-type]


class ArmMachine:
    """The I++ server's view of the arm: the probe library, the live point and the active
    parameter set's id (a tool change is remembered until the set changes)."""

    def __init__(
        self,
        probes: ProbeService,
        pipeline: PointPipeline,
        active_set_id: Callable[[], int],
        stale_s: float,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self._probes = probes
        self._pipeline = pipeline
        self._active_set_id = active_set_id
        self._stale_s = stale_s
        self._clock = clock
        self._active: tuple[float, int, Tool | None] | None = None

    def tools(self) -> list[Tool]:
        return [Tool(p.name, p.ball_diameter_mm / 2.0) for p in self._probes.probes()]

    def active_tool(self) -> Tool | None:
        cached = self._active
        now, set_id = self._clock(), self._active_set_id()
        if cached is not None and now - cached[0] < ACTIVE_TOOL_TTL_S and cached[1] == set_id:
            return cached[2]
        probe = self._probes.active()
        tool = None if probe is None else Tool(probe.name, probe.ball_diameter_mm / 2.0)
        self._active = (now, set_id, tool)
        return tool

    def change_tool(self, name: str) -> Tool:
        try:
            probe = self._probes.activate(name).probe
        except NotFoundError:
            raise KeyError(name) from None
        except (ConflictError, ServiceError, StoreError) as exc:
            raise MachineError(str(exc)) from None
        tool = Tool(probe.name, probe.ball_diameter_mm / 2.0)
        self._active = (self._clock(), self._active_set_id(), tool)
        return tool

    def position(self) -> Hit | None:
        point = self._pipeline.latest()
        if point is None or time.time() - point.host_time > self._stale_s:
            return None
        return hit_of(point)
