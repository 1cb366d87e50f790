"""What a session does with the frames that arrive: samples to points, events, STATUS.

`FrameDispatcher.feed` is the whole hot path of the reader thread: bytes in, batches of
compensated points and events out to the pipeline. The benchmark drives exactly this method.
What the session sends, and when, lives in `Session` (session.py), which builds on this class.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable

import numpy as np

from aacmm_daemon.driver.clocksync import ClockSync
from aacmm_daemon.driver.commands import CommandChannel, PendingCommand
from aacmm_daemon.driver.compensation import Compensator, encoder_error_joints
from aacmm_daemon.driver.events import BootKey, EventLedger
from aacmm_daemon.driver.pipeline import PointPipeline
from aacmm_daemon.driver.points import ButtonChange, TriggerEvent
from aacmm_daemon.driver.recovery import EventRecovery
from aacmm_daemon.driver.statistics import Counters
from firmware_protocol import (
    SAMPLE_RECORD,
    Ack,
    Batch,
    ButtonEvent,
    Clock,
    Flag,
    Frame,
    IdentifyReply,
    Nak,
    ProbeEvent,
    Sample,
    Status,
    StreamDecoder,
    StreamState,
)
from firmware_protocol.bulk import records_from_frames

log = logging.getLogger(__name__)

_NO_SAMPLES = np.empty(0, dtype=SAMPLE_RECORD)

SMALL_READ_BYTES = 288
"""Reads up to this size (eight SAMPLE frames) take the byte-wise decoder."""

RESTART_RETRY_S = 1.0
"""While a fault keeps the arm from streaming, START_STREAM is tried again this often, in
case the STATUS that reports the fault cleared was lost on the line."""


class FrameDispatcher:
    """The receiving half of one connection; answers go to the session's command channel."""

    def __init__(
        self,
        commands: CommandChannel,
        pipeline: PointPipeline,
        ledger: EventLedger,
        counters: Counters,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
    ) -> None:
        self.commands = commands
        self.pipeline = pipeline
        self.ledger = ledger
        self.counters = counters
        self.decoder = StreamDecoder()
        self.identity: IdentifyReply | None = None
        self.boot: BootKey = ("", 0)
        """(serial, boot_id) of the connected device, once identified."""
        self.clock_sync: ClockSync | None = None
        self.compensator: Compensator | None = None
        self.device_streaming = False
        self.fault = 0
        self._clock = clock
        self._wall = wall
        self._now = clock()
        self.last_frame_at = self._now
        self._early: list[Frame] = []
        self._rate: int | None = None
        self._restart_at = math.inf
        self._clock_query: PendingCommand | None = None
        self.recovery: EventRecovery | None = None
        self._joint_errors = 0
        self._gaps_before_read = 0
        self._contact_pending = True
        self._us_per_tick = 1.0
        self._handlers: dict[type, Callable[[Frame, float], None]] = {
            Ack: self._answer,
            Nak: self._answer,
            Clock: self._answer,
            IdentifyReply: self._answer,
            ProbeEvent: self._probe,
            ButtonEvent: self._button,
            Status: self._status,
        }

    # -- the hot path ------------------------------------------------------------------------
    def feed(self, data: bytes, received_at: float) -> None:
        """Bytes from the port, read at host monotonic ``received_at``."""
        self._now = received_at
        if self._contact_pending and self._clock_query is not None:
            self._gaps_before_read = self.decoder.sequence_gaps  # this read may hold T0
        if len(data) > SMALL_READ_BYTES:
            self._dispatch(self.decoder.feed_batch(data), received_at)
            return
        # A few frames: the byte-wise decoder beats the bulk path's fixed numpy cost.
        frames = self.decoder.feed(data)
        samples = [f for f in frames if type(f.message) is Sample]
        if len(samples) == len(frames):
            others: list[Frame] = []
        else:
            others = [f for f in frames if type(f.message) is not Sample]
        records = records_from_frames(samples) if samples else _NO_SAMPLES
        self._dispatch(Batch(records, others), received_at)

    def expire_partial(self, now: float) -> None:
        """Nothing arrived for a read timeout: a held partial frame is garbage (idle rule)."""
        if self.decoder.pending:
            self._dispatch(self.decoder.expire_batch(), now)

    def _dispatch(self, batch: Batch, received_at: float) -> None:
        samples, frames = batch
        if frames:
            self.last_frame_at = received_at
            handlers = self._handlers
            for frame in frames:
                handler = handlers.get(type(frame.message))
                if handler is not None:
                    handler(frame, received_at)
        if samples.shape[0]:
            self.last_frame_at = received_at
            self._samples(samples)

    def _samples(self, records: np.ndarray) -> None:
        sync, compensator, counters = self.clock_sync, self.compensator, self.counters
        counters.samples_received += records.shape[0]
        if sync is None or compensator is None or not sync.ready:
            counters.samples_ignored += records.shape[0]
            return
        ticks = sync.widen(records["time"], self._now)
        host = sync.host_time(ticks, self._wall() - self._clock())
        if self._us_per_tick == 1.0:
            device_us = ticks
        else:
            device_us = np.rint(ticks * self._us_per_tick).astype(np.int64)
        batch, refused = compensator.batch(records, device_us, host, self.pipeline.model)
        if refused:
            counters.encoder_error_frames += refused
        if batch is not None:
            counters.points_computed += len(batch)
            self.pipeline.publish_points(batch)

    # -- frames other than SAMPLE --------------------------------------------------------------
    def _answer(self, frame: Frame, received_at: float) -> None:
        self.commands.handle(frame.message, received_at)

    def _times(self, time32: int, received_at: float) -> tuple[int, int, float]:
        """(device µs, device ticks, host unix s) of an event's 32-bit time."""
        sync = self.clock_sync
        assert sync is not None
        ticks = sync.widen_event(time32, received_at)
        host = sync.host_time_one(ticks) + (self._wall() - self._clock())
        return round(ticks * self._us_per_tick), ticks, host

    def _probe(self, frame: Frame, received_at: float) -> None:
        event: ProbeEvent = frame.message
        if self.compensator is None or self.clock_sync is None or not self.clock_sync.ready:
            self._early.append(frame)  # placed in time, hence owned or not, after the CLOCK
            return
        serial, boot_id = boot = self.boot
        replayed = bool(event.flags & Flag.REPLAY)
        recovery = self.recovery
        if replayed and recovery.outstanding is not None:
            self.commands.touch(received_at)  # SPEC section 9 rule 7
            recovery.replayed(event.event_id, received_at)
        device_us, ticks, host = self._times(event.time, received_at)
        deliver, wanted = self.ledger.accept(boot, event.event_id, ticks)
        # While a RESEND_EVENTS is out, its answer asks for whatever is still wanted.
        if wanted and recovery.outstanding is None and (request := self.ledger.wanted(boot)):
            log.warning(
                "probe trigger %d: re-requesting the ids from %d", event.event_id, request[0]
            )
            recovery.ask(*request, received_at)
        if not deliver:
            return
        point = self.compensator.point(
            frame.seq, device_us, host, event.counts, event.flags, self.pipeline.model
        )
        if point is None:
            self.counters.encoder_error_frames += 1
            self.counters.triggers_rejected += 1
            log.error(
                "probe trigger %d discarded: encoder error on joint(s) %s at the trigger instant",
                event.event_id,
                encoder_error_joints(event.flags),
            )
            return
        self.pipeline.publish_trigger(
            TriggerEvent(event.event_id, boot_id, point, replayed, serial=serial)
        )

    def _button(self, frame: Frame, received_at: float) -> None:
        event: ButtonEvent = frame.message
        if self.clock_sync is None or not self.clock_sync.ready:
            self._early.append(frame)
            return
        device_us, _, host = self._times(event.time, received_at)
        self.pipeline.publish_button(ButtonChange(device_us, host, event.buttons, event.changed))

    def _status(self, frame: Frame, received_at: float) -> None:
        status: Status = frame.message
        self.counters.device_overruns = status.overruns
        if status.joint_error_mask != self._joint_errors:
            self._joint_errors = status.joint_error_mask
            joints = [j + 1 for j in range(6) if status.joint_error_mask & (1 << j)]
            if joints:
                log.error("the arm reports an encoder error on joint(s) %s", joints)
            else:
                log.info("the arm reports all encoders healthy again")
        if status.error_code != self.fault:
            if status.error_code:
                log.error("the arm reports fault code %d", status.error_code)
            else:
                log.info("the arm reports its fault %d cleared", self.fault)
            self.fault = status.error_code
        if self._rate is None:
            return  # still connecting: the stream is not ours yet
        if status.state == StreamState.IDLE:
            if self.device_streaming:
                log.warning("the arm stopped streaming (fault code %d)", status.error_code)
            self.device_streaming = False
            delay = RESTART_RETRY_S if status.error_code else 0.0
            self._restart_at = min(self._restart_at, received_at + delay)
        elif status.state == StreamState.STREAMING:
            self.device_streaming = True
