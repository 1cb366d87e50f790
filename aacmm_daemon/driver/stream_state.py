"""The receiving half of the host protocol core: bytes to frames, SAMPLEs to points, and the
state of the arm's stream from its STATUS frames.

`StreamKeeper.feed` is the hot path of the reader thread: reads paced into batches
(`LinkTiming.pace_s`), bulk decode, vectorised compensation (a scalar path for tiny batches),
one `PointsReady` per batch. Frames other than SAMPLE go back to the protocol's dispatcher.
"""

from __future__ import annotations

import logging
import math
import re
from typing import TYPE_CHECKING

import numpy as np

from aacmm_daemon.driver.commands import PendingCommand
from aacmm_daemon.driver.effects import PointsReady
from aacmm_daemon.driver.statistics import Counters
from firmware_protocol import (
    PAYLOAD_LENGTH,
    SAMPLE_RECORD,
    SYNC,
    Batch,
    Frame,
    NakError,
    Sample,
    Status,
    StreamDecoder,
    StreamState,
)
from firmware_protocol.bulk import records_from_frames
from firmware_protocol.messages import MessageType

if TYPE_CHECKING:
    from aacmm_daemon.driver.protocol import HostProtocol

log = logging.getLogger(__name__)

_NO_SAMPLES = np.empty(0, dtype=SAMPLE_RECORD)

SMALL_READ_BYTES = 288
"""Reads up to this size (eight SAMPLE frames) take the byte-wise decoder."""

_EVENT_HEADER = re.compile(
    b"|".join(
        re.escape(bytes((SYNC, PAYLOAD_LENGTH[t]))) + b"." + re.escape(bytes((t,)))
        for t in (MessageType.PROBE_EVENT, MessageType.BUTTON_EVENT)
    ),
    re.DOTALL,
)
"""SYNC, LEN, any SEQ, TYPE of a probe or button event: a read that holds one is decoded at
once, so pacing never delays a trigger (a false match only decodes a little early)."""

PACE_BYTES = 65536
"""Held reads are decoded once they add up to this much (the bulk path's cost per frame is
flat from here on)."""

RESTART_RETRY_S = 1.0
"""While a fault keeps the arm from streaming, START_STREAM is tried again this often, in
case the STATUS that reports the fault cleared was lost on the line."""


class StreamKeeper:
    """One connection's decoder and what the arm's stream is doing."""

    def __init__(self, protocol: HostProtocol, counters: Counters) -> None:
        self.protocol = protocol
        self.counters = counters
        self.decoder = StreamDecoder()
        self.device_streaming = False
        self.fault = 0
        self.rate_hz = 0
        """The rate the host keeps the arm streaming at; 0 until START_STREAM is answered."""
        self.restart_at = math.inf
        self._joint_errors = 0
        self._last_data_at = 0.0
        self._held: list[bytes] = []
        self._held_bytes = 0
        self.flush_at = math.inf
        """When the held reads are due to be decoded (inf: nothing held)."""

    # -- bytes in ----------------------------------------------------------------------------
    def feed(self, data: bytes, received_at: float) -> None:
        """Bytes from the port, read at host monotonic ``received_at``. While the arm streams
        and no command is out they may be held (pacing); an answer is never held, so a CLOCK
        reply is timed by the read that brought it."""
        self._last_data_at = received_at
        if not self._held:
            self.flush_at = received_at + self.protocol.timing.pace_s
        self._held.append(data)
        self._held_bytes += len(data)
        if (
            self._held_bytes < PACE_BYTES
            and received_at < self.flush_at
            and self.device_streaming
            and not self.protocol.commands.outstanding
            and _EVENT_HEADER.search(data) is None
        ):
            return
        self._decode(received_at)

    @property
    def holding(self) -> bool:
        """Whether read bytes wait for `flush_at` to be decoded."""
        return bool(self._held)

    def _decode(self, received_at: float) -> None:
        """The held reads as one, dated by the last read (as one read is dated by its end):
        its 32-bit times are widened near it and its frames count as received then."""
        held = self._held
        data = held[0] if len(held) == 1 else b"".join(held)
        self._held, self._held_bytes, self.flush_at = [], 0, math.inf
        self.protocol.note_read()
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

    def flush(self) -> None:
        """Decode what is held now: its time is up, or the connection ends."""
        if self._held:
            self._decode(self._last_data_at)

    def expiry(self) -> float:
        """When held reads are due, or a partial frame turns to garbage (SPEC section 6)."""
        if not self.decoder.pending:
            return self.flush_at
        return min(self.flush_at, self._last_data_at + self.protocol.timing.idle_s)

    def expire(self, now: float) -> None:
        if now >= self.expiry():
            self.flush()  # what is held may complete the partial frame
        if self.decoder.pending and now >= self._last_data_at + self.protocol.timing.idle_s:
            self._dispatch(self.decoder.expire_batch(), now)

    def _dispatch(self, batch: Batch, received_at: float) -> None:
        samples, frames = batch
        protocol = self.protocol
        if frames:
            protocol.last_frame_at = received_at
            for frame in frames:
                protocol.dispatch(frame, received_at)
        if samples.shape[0]:
            protocol.last_frame_at = received_at
            self._samples(samples, received_at)

    def _samples(self, records: np.ndarray, received_at: float) -> None:
        counters = self.counters
        counters.samples_received += records.shape[0]
        measurement = self.protocol.measurement
        if measurement is None or not measurement.dated:
            counters.samples_ignored += records.shape[0]
            return
        batch = measurement.samples(records, received_at, self.protocol.wall_offset_s)
        if batch is not None:
            self.protocol.emit(PointsReady(batch))

    # -- the arm's stream --------------------------------------------------------------------
    def keep(self, rate_hz: int, started: bool, now: float) -> None:
        """From now on keep the arm streaming at ``rate_hz`` (``started``: it streams now)."""
        self.rate_hz = rate_hz
        self.device_streaming = started
        self.restart_at = math.inf if started else now + RESTART_RETRY_S

    def restarted(self, pending: PendingCommand, now: float) -> None:
        """The answer to a START_STREAM sent to restart the stream."""
        if pending.acked:
            self.device_streaming = True
            log.info("the arm streams again at %d Hz", self.rate_hz)
            return
        if pending.nak_error != NakError.NOT_ALLOWED:
            log.warning("%s; trying again in %.0f s", pending.describe(), RESTART_RETRY_S)
        self.restart_at = now + RESTART_RETRY_S

    def status(self, frame: Frame, received_at: float) -> None:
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
        if not self.rate_hz:
            return  # still connecting: the stream is not ours yet
        if status.state == StreamState.IDLE:
            if self.device_streaming:
                log.warning("the arm stopped streaming (fault code %d)", status.error_code)
            self.device_streaming = False
            delay = RESTART_RETRY_S if status.error_code else 0.0
            self.restart_at = min(self.restart_at, received_at + delay)
        elif status.state == StreamState.STREAMING:
            self.device_streaming = True
