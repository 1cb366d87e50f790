"""The firmware's protocol engine: host bytes in, device frames out, no I/O.

Samples are produced by catching up to "now": every sample instant that has passed since
the last poll (schedule.py) becomes a frame stamped with its exact device time, so the output
rate is exact however late the caller wakes. When the caller's transmit buffer has no room,
samples are skipped as a real firmware's full TX FIFO would skip them (counted as overruns,
flag bit 14 on the next sample sent); they never consume a SEQ, so the host sees no sequence
gap.

Every other frame has a room of its own beyond the caller's budget (SPEC section 10,
"Blocked link"): at least 16 frames, so a host that holds the port open without reading
cannot make memory grow. A frame that does not fit is discarded but still consumes a SEQ, so
the host sees a gap when it reads again. Replayed events wait for room instead, and commands
that arrive meanwhile wait behind them, so answers keep the order of the commands.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, replace

import numpy as np

from aacmm_daemon.emulator.arm import EmulatedArm
from aacmm_daemon.emulator.events import ArmEvent, ButtonEdge, LatchedProbe
from aacmm_daemon.emulator.schedule import SampleSchedule
from aacmm_daemon.emulator.temperature import TemperatureReporter
from firmware_protocol import (
    MAX_FRAME,
    PAYLOAD_LENGTH,
    SAMPLE_RECORD,
    Ack,
    ButtonEvent,
    Clock,
    DecoderStats,
    Flag,
    Frame,
    GetClock,
    Identify,
    IdentifyReply,
    Message,
    MessageType,
    Nak,
    NakError,
    Ping,
    ProbeEvent,
    ResendEvents,
    SetTemperatureReports,
    StartStream,
    Status,
    StopStream,
    StreamDecoder,
    StreamState,
    Unknown,
    encode,
    encode_samples,
    is_command,
)
from firmware_protocol.messages import FRAME_OVERHEAD

STATUS_PERIOD_S = 1.0
IDLE_EXPIRY_S = 0.05
"""SPEC section 6 idle rule: a partial command with no byte for this long is given up."""
SAMPLE_FRAME_BYTES = PAYLOAD_LENGTH[MessageType.SAMPLE] + FRAME_OVERHEAD
EVENT_FRAME_BYTES = PAYLOAD_LENGTH[MessageType.PROBE_EVENT] + FRAME_OVERHEAD
ANSWER_FRAME_BYTES = PAYLOAD_LENGTH[MessageType.NAK] + FRAME_OVERHEAD
NON_SAMPLE_ROOM = 16 * MAX_FRAME
"""Bytes of non-SAMPLE frames held beyond the caller's budget: 16 of the largest frame."""
COMMAND_BACKLOG = 64
"""Commands held while a replay waits for room; more are lost, as by a full receive FIFO."""
_U32 = 0xFFFFFFFF


@dataclass(slots=True)
class EngineStats:
    """Counters since the engine was made (it lives as long as the arm stays powered)."""

    frames: int = 0
    bytes: int = 0
    samples: int = 0
    overruns: int = 0
    commands: int = 0
    naks: int = 0
    events: int = 0
    replays: int = 0
    discarded: int = 0
    ignored: int = 0
    commands_dropped: int = 0


@dataclass(slots=True)
class _Replay:
    """A RESEND_EVENTS being answered: the held events still to send, then its ACK/NAK."""

    events: deque[LatchedProbe]
    answer: Ack | Nak


class DeviceEngine:
    """One arm's protocol side. Drive it from one thread: ``receive`` then ``poll``."""

    def __init__(self, arm: EmulatedArm) -> None:
        self.arm = arm
        self._decoder = StreamDecoder(keep_unknown=True)
        self._stats = EngineStats()
        self._seq = 0
        self._schedule = SampleSchedule(arm.clock.hz)
        self._next_status = 0.0
        self._overrun_pending = False
        self._last_rx = 0.0
        self._room: int | None = None
        self._replay: _Replay | None = None
        self._backlog: deque[Frame] = deque()
        self._status_sent = self._status_key()
        self._thermometer = TemperatureReporter()

    @property
    def streaming(self) -> bool:
        return self._schedule.rate_hz > 0

    @property
    def rate_hz(self) -> int:
        return self._schedule.rate_hz

    @property
    def stats(self) -> EngineStats:
        return replace(self._stats)

    @property
    def decoder_stats(self) -> DecoderStats:
        """What the device made of the host's bytes (CRC errors are silently ignored)."""
        return self._decoder.stats

    def reset_link(self) -> None:
        """The host went away (unplug): stop streaming and forget what it asked for."""
        self._stop_stream()
        self._replay = None
        self._backlog.clear()
        self._status_sent = self._status_key()
        self._decoder.reset()

    # -- host -> device ----------------------------------------------------------------------
    def receive(
        self, data: bytes, now: float | None = None, budget: int | None = None
    ) -> list[bytes]:
        """Frames answering every complete command in ``data``, in order.

        ``budget`` is the free room (bytes) in the caller's transmit buffer, as for ``poll``.
        """
        now = self.arm.now() if now is None else now
        self._last_rx = now
        out: list[bytes] = []
        self._room = None if budget is None else budget + NON_SAMPLE_ROOM
        self._handle_all(self._decoder.feed(data), now, out)
        return out

    def _handle_all(self, frames: list[Frame], now: float, out: list[bytes]) -> None:
        for frame in frames:
            message = frame.message
            kind = message.type if isinstance(message, Unknown) else int(message.TYPE)
            if not is_command(kind):
                # SPEC section 9 rule 6: answering device frames on an echoing link would
                # make the device answer itself, and then its own NAKs, forever.
                self._stats.ignored += 1
            elif self._replay is None and not self._backlog:
                self._stats.commands += 1
                self._handle(frame, kind, now, out)
            elif len(self._backlog) < COMMAND_BACKLOG:
                self._stats.commands += 1
                self._backlog.append(frame)
            else:
                self._stats.commands_dropped += 1
        self._catch_up(now, out)

    def _catch_up(self, now: float, out: list[bytes]) -> None:
        """Send what a waiting replay has room for, then the commands queued behind it."""
        while self._replay is not None or self._backlog:
            if self._replay is not None and not self._continue_replay(out):
                return
            if self._backlog:
                frame = self._backlog.popleft()
                message = frame.message
                kind = message.type if isinstance(message, Unknown) else int(message.TYPE)
                self._handle(frame, kind, now, out)

    def _handle(self, frame: Frame, kind: int, now: float, out: list[bytes]) -> None:
        message = frame.message
        if isinstance(message, Identify):
            self._emit(self._identity(), out)
        elif isinstance(message, StartStream):
            if not 1 <= message.rate_hz <= self.arm.max_rate_hz:
                self._nak(frame.seq, kind, NakError.BAD_ARGUMENT, out)
                return
            if self.arm.error_code:
                self._nak(frame.seq, kind, NakError.NOT_ALLOWED, out)
                self._emit(self._status(), out)  # so that the host can report the fault
                return
            if message.rate_hz != self._schedule.rate_hz:
                self._start(message.rate_hz, now)
        elif isinstance(message, StopStream):
            self._stop_stream()
        elif isinstance(message, GetClock):
            # Latched now, not at ``now`` (taken before the read that brought the command):
            # a clock read before the command arrived would break the host's round-trip bound.
            self._emit(Clock(frame.seq, self.arm.device_ticks(max(now, self.arm.now()))), out)
        elif isinstance(message, ResendEvents):
            held, gone = self.arm.held_events(message.first_event_id, message.count)
            answer: Ack | Nak = Ack(frame.seq, kind)
            if gone:
                answer = Nak(frame.seq, kind, int(NakError.EVENT_GONE))
            self._replay = _Replay(deque(held), answer)
            self._continue_replay(out)
            return
        elif isinstance(message, SetTemperatureReports):
            for reply in self._thermometer.command(self.arm, frame.seq, message.interval_ms, now):
                self._stats.naks += isinstance(reply, Nak)
                self._emit(reply, out)
            return
        elif not isinstance(message, Ping):
            self._nak(frame.seq, kind, NakError.UNKNOWN_COMMAND, out)
            return
        self._emit(Ack(frame.seq, kind), out)
        self._status_on_change(out)

    def _continue_replay(self, out: list[bytes]) -> bool:
        """Replays as room frees up (SPEC section 10, "Blocked link"); True once answered."""
        replay = self._replay
        assert replay is not None
        while replay.events:
            if self._room is not None and self._room < EVENT_FRAME_BYTES:
                return False
            self._emit(self._probe_message(replay.events.popleft(), replay=True), out)
            self._stats.replays += 1
        if self._room is not None and self._room < ANSWER_FRAME_BYTES:
            return False
        if isinstance(replay.answer, Nak):
            self._stats.naks += 1
        self._emit(replay.answer, out)
        self._replay = None
        return True

    def _nak(self, seq: int, kind: int, error: NakError, out: list[bytes]) -> None:
        self._stats.naks += 1
        self._emit(Nak(seq, kind, int(error)), out)

    def _identity(self) -> IdentifyReply:
        arm = self.arm
        major, minor = arm.protocol_version
        return IdentifyReply(
            protocol_major=major,
            protocol_minor=minor,
            firmware=arm.firmware_version,
            max_rate_hz=arm.max_rate_hz,
            clock_hz=arm.clock.hz,
            boot_id=arm.boot_id,
            serial=arm.serial,
            counts_per_rev=arm.counts_per_rev,
        )

    def _start(self, rate_hz: int, now: float) -> None:
        """A new schedule; a pending overrun flag carries over a change of rate (section 10)."""
        self._schedule.start(rate_hz, self.arm.device_ticks(now))
        self._next_status = now + STATUS_PERIOD_S

    def _stop_stream(self) -> None:
        """Stop sampling; a pending overrun flag belongs to the stream and goes with it."""
        self._schedule.stop()
        self._overrun_pending = False

    @property
    def waiting(self) -> bool:
        """A replay, or commands behind it, wait for room in the caller's buffer."""
        return self._replay is not None or bool(self._backlog)

    # -- device -> host ----------------------------------------------------------------------
    def next_due(self) -> float | None:
        """Host instant of the next sample, periodic STATUS or idle expiry; None if none."""
        due = []
        if self._decoder.pending:
            due.append(self._last_rx + IDLE_EXPIRY_S)
        if self._schedule.rate_hz:
            due.append(self.arm.host_time(self._schedule.next_ticks()))
            due.append(self._next_status)
        if self._thermometer.next_due is not None:
            due.append(self._thermometer.next_due)
        return min(due) if due else None

    def poll(self, now: float | None = None, budget: int | None = None) -> list[bytes]:
        """Everything due by ``now``: samples, events, STATUS, answers to expired commands.

        ``budget`` is the free room (bytes) in the caller's transmit buffer, negative when
        other frames have eaten into their own room: samples beyond it are skipped as
        overruns, other frames beyond ``budget + NON_SAMPLE_ROOM`` are discarded.
        """
        now = self.arm.now() if now is None else now
        out: list[bytes] = []
        self._room = None if budget is None else budget + NON_SAMPLE_ROOM
        if self._decoder.pending and now - self._last_rx >= IDLE_EXPIRY_S:
            self._handle_all(self._decoder.expire(), now, out)
        else:
            self._catch_up(now, out)
        if self._schedule.rate_hz and self.arm.error_code:
            self._stop_stream()
        self._status_on_change(out)
        events = self.arm.take_pending()
        room = None
        if self._room is not None:
            room = self._room - NON_SAMPLE_ROOM - EVENT_FRAME_BYTES * len(events)
        ticks = self._due_ticks(self.arm.device_ticks(now), room)
        cut = np.searchsorted(ticks, [e.ticks for e in events], side="right")
        start = 0
        for event, stop in zip(events, cut, strict=True):
            self._emit_samples(ticks[start:stop], out)
            self._emit(self._event_message(event), out)
            start = stop
        self._emit_samples(ticks[start:], out)
        self._stats.events += len(events)
        if self._schedule.rate_hz and now >= self._next_status:
            self._emit(self._status(), out)
            while self._next_status <= now:
                self._next_status += STATUS_PERIOD_S
        if self._thermometer.due(now):
            self._emit(self._thermometer.report(self.arm, now), out)
        return out

    def _due_ticks(self, ticks_now: int, room: int | None) -> np.ndarray:
        """Device times of the sample instants passed since the last poll that fit ``room``."""
        fit = None if room is None else room // SAMPLE_FRAME_BYTES
        ticks, skipped = self._schedule.due(ticks_now, fit)
        if skipped:
            self._stats.overruns += skipped
            self._overrun_pending = True
        return ticks

    def _emit_samples(self, ticks: np.ndarray, out: list[bytes]) -> None:
        n = ticks.shape[0]
        if not n:
            return
        counts, flags = self.arm.sample(ticks)
        records = np.empty(n, dtype=SAMPLE_RECORD)
        records["seq"] = (self._seq + np.arange(n)) & 0xFF
        records["time"] = ticks & _U32
        records["counts"] = counts
        records["flags"] = flags
        if self._overrun_pending:
            records["flags"][0] |= int(Flag.SAMPLE_OVERRUN)
            self._overrun_pending = False
        data = encode_samples(records)
        self._seq = (self._seq + n) & 0xFF
        self._stats.frames += n
        self._stats.samples += n
        self._stats.bytes += len(data)
        if self._room is not None:
            self._room -= len(data)
        out.append(data)

    def _event_message(self, event: ArmEvent) -> Message:
        if isinstance(event, ButtonEdge):
            return ButtonEvent(event.ticks & _U32, event.buttons, event.changed)
        return self._probe_message(event, replay=False)

    @staticmethod
    def _probe_message(event: LatchedProbe, replay: bool) -> ProbeEvent:
        flags = event.flags | Flag.REPLAY if replay else event.flags
        return ProbeEvent(event.event_id, event.ticks & _U32, event.counts, int(flags))

    def _status_key(self) -> tuple[int, int, int]:
        state = StreamState.STREAMING if self._schedule.rate_hz else StreamState.IDLE
        return int(state), self.arm.encoder_error_mask, self.arm.error_code

    def _status(self) -> Status:
        self._status_sent = key = self._status_key()
        return Status(*key, self._stats.overruns & _U32)

    def _status_on_change(self, out: list[bytes]) -> None:
        if self._status_key() != self._status_sent:
            self._emit(self._status(), out)

    def _emit(self, message: Message, out: list[bytes]) -> None:
        """Give the frame its SEQ; discard it if its room is full (SPEC section 5)."""
        data = encode(message, self._seq)
        self._seq = (self._seq + 1) & 0xFF
        if self._room is not None:
            if len(data) > self._room:
                self._stats.discarded += 1
                return
            self._room -= len(data)
        self._stats.frames += 1
        self._stats.bytes += len(data)
        out.append(data)
