"""Everything the HTTP layer needs, built once by the composition root and handed to the app."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from aacmm_daemon.api.security import SecurityPolicy
from aacmm_daemon.api.streaming import StreamHub
from aacmm_daemon.services import (
    CalibrationService,
    CaptureService,
    ParameterService,
    ProbeService,
    VerificationService,
)
from aacmm_daemon.store import Store

if TYPE_CHECKING:
    from aacmm_daemon.api.connections import ConnectionGate
    from aacmm_daemon.api.read_limits import ReadLimit
    from aacmm_daemon.driver import ArmLink, PointPipeline
    from aacmm_daemon.emulator.process import ArmProcess


@dataclass
class AppContext:
    """The app's whole state; `emulator` is set only in emulator mode."""

    store: Store
    pipeline: PointPipeline
    link: ArmLink
    parameters: ParameterService
    capture: CaptureService
    calibrations: CalibrationService
    url: str
    emulator: ArmProcess | None = None
    """The emulated arm's controls (its process), in emulator mode only."""
    security: SecurityPolicy = field(default_factory=SecurityPolicy)
    started: float = field(default_factory=time.time)
    connections: ConnectionGate | None = None
    """The HTTP server's connection gate, set by the daemon before it serves."""
    read_limit: ReadLimit | None = None
    """The budget of reads (None: unlimited)."""
    streams: StreamHub = field(init=False)
    probes: ProbeService = field(init=False)
    verifications: VerificationService = field(init=False)

    def __post_init__(self) -> None:
        """The services that need nothing but the store and the parameter service are made
        here, so the composition root does not change when one is added."""
        self.streams = StreamHub(self.pipeline)
        self.probes = ProbeService(self.store, self.parameters)
        self.verifications = VerificationService(self.store, self.parameters)

    def reader_alive(self) -> bool:
        """Whether the serial reader thread runs (what the systemd watchdog vouches for)."""
        thread = self.link.reader_thread
        return thread is not None and thread.is_alive()
