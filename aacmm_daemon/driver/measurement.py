"""Where and when: a connected device's SAMPLEs and events dated and compensated.

The data path of the host protocol core, with no protocol state: the device clock mapped to
host time (`ClockSync`), encoder counts to probe points with the active parameter set (read
once per batch from the one `CompensationModel`), into `PointBatch`, `Point`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from aacmm_daemon.driver.clocksync import ClockSync
from aacmm_daemon.driver.compensation import CompensationModel, Compensator
from aacmm_daemon.driver.points import Point, PointBatch
from aacmm_daemon.driver.statistics import Counters
from firmware_protocol import IdentifyReply


class Measurement:
    """One identified device: its clock sync, its compensator, the shared active model."""

    def __init__(
        self,
        identity: IdentifyReply,
        model: CompensationModel,
        counters: Counters,
        upstream_s: float = 0.0,
    ) -> None:
        """``upstream_s``: how long a CLOCK frame takes to reach the host (a 1.1 device reads
        its clock just before sending it, SPEC section 13; a 1.0 device may read it anywhere
        in the round trip)."""
        self.compensator = Compensator(identity.counts_per_rev)
        self.clock_sync = ClockSync(
            identity.clock_hz, upstream_s=upstream_s if identity.protocol_minor >= 1 else None
        )
        self.model = model
        self.counters = counters
        self._us_per_tick = 1e6 / identity.clock_hz

    @property
    def dated(self) -> bool:
        """Whether 32-bit times can be placed yet (a CLOCK reply has come)."""
        return self.clock_sync.ready

    def samples(
        self, records: np.ndarray, received_at: float, wall_offset_s: float
    ) -> PointBatch | None:
        """Points of SAMPLE records received at host monotonic ``received_at``."""
        sync, counters = self.clock_sync, self.counters
        ticks = sync.widen(records["time"], received_at)
        host = sync.host_time(ticks, wall_offset_s)
        if self._us_per_tick == 1.0:
            device_us = ticks
        else:
            device_us = np.rint(ticks * self._us_per_tick).astype(np.int64)
        batch, refused = self.compensator.batch(records, device_us, host, self.model.active)
        if refused:
            counters.encoder_error_frames += refused
        if batch is not None:
            counters.points_computed += len(batch)
        return batch

    def times(
        self, time32: int, received_at: float, wall_offset_s: float
    ) -> tuple[int, int, float]:
        """(device µs, device ticks, host unix s) of an event's 32-bit time."""
        sync = self.clock_sync
        ticks = sync.widen_event(time32, received_at)
        host = sync.host_time_one(ticks) + wall_offset_s
        return round(ticks * self._us_per_tick), ticks, host

    def point(
        self, seq: int, device_us: int, host: float, counts: Sequence[int], flags: int
    ) -> Point | None:
        """The probe point of latched counts; None when an encoder was in error."""
        return self.compensator.point(seq, device_us, host, counts, flags, self.model.active)
