"""The host side of SPEC.md for one connection, as a protocol object with no I/O.

Bytes, timer ticks and the current time go in; effects (effects.py) come out: bytes to write,
points, triggers and button changes to publish, first contacts to record, state changes, and
the end of the connection. It has no port, no thread and no clock of its own, the way h11 is
to uvicorn; `ArmLink` is the read loop around it, and tests drive it with scripted bytes and
a moved clock.

Phases (SPEC section 16): STOP_STREAM (section 14, "Host change"), IDENTIFY and the version
check, a burst of GET_CLOCKs (the first is first contact with a new boot, section 11.2),
START_STREAM, then RUNNING: one command at a time (section 9 rule 1) among a stream restart,
event re-requests, clock queries and, while the arm does not stream, PINGs. Frames of every
type are accepted in every phase (section 14). Where a new device message type is handled:
`_handlers` in `__init__` (a frame of a type without a handler is ignored).
"""

from __future__ import annotations

import logging
import math
from collections import deque
from collections.abc import Callable

from aacmm_daemon.driver.commands import (
    CommandChannel,
    PendingCommand,
)
from aacmm_daemon.driver.compensation import (
    CompensationModel,
)
from aacmm_daemon.driver.effects import (
    Effect,
    LinkFailed,
    StateChanged,
    Trouble,
    Write,
)
from aacmm_daemon.driver.errors import (
    ArmFaultError,
    LinkError,
    StaleLinkError,
)
from aacmm_daemon.driver.events import RESEND_COUNT, BootKey, EventLedger
from aacmm_daemon.driver.handshake import Handshake
from aacmm_daemon.driver.intake import EventIntake
from aacmm_daemon.driver.measurement import Measurement
from aacmm_daemon.driver.recovery import EventRecovery
from aacmm_daemon.driver.statistics import Counters, LinkState
from aacmm_daemon.driver.stream_state import StreamKeeper
from aacmm_daemon.driver.timing import (
    CLOCK_FAST_PERIOD_S,
    CLOCK_FAST_S,
    CLOCK_INTERVAL_S,
    GAP_SETTLE_S,
    LinkTiming,
    Phase,
    stale_limit,
)
from firmware_protocol import (
    PROTOCOL_MAJOR,
    TEMPERATURE_SINCE_MINOR,
    Ack,
    ButtonEvent,
    Clock,
    Frame,
    GetClock,
    HostMessage,
    IdentifyReply,
    Nak,
    Ping,
    ProbeEvent,
    SetTemperatureReports,
    StartStream,
    Status,
    StopStream,
    Temperature,
)

log = logging.getLogger(__name__)


class HostProtocol:
    """One connection to one arm, from the first command to the end; a reconnect makes a new
    one. Not thread-safe: one I/O loop drives it."""

    def __init__(
        self,
        model: CompensationModel,
        ledger: EventLedger,
        counters: Counters,
        timing: LinkTiming | None = None,
        name: str = "the arm",
    ) -> None:
        self.model = model
        self.ledger = ledger
        self.counters = counters
        self.timing = timing = LinkTiming() if timing is None else timing
        self.name = name
        self.commands = CommandChannel(self._write, self._clock, timing.command_attempts)
        self.stream = StreamKeeper(self, counters)
        self.intake = EventIntake(self)
        self.identity: IdentifyReply | None = None
        self.boot: BootKey = ("", 0)
        self.measurement: Measurement | None = None
        self.recovery: EventRecovery | None = None
        self.phase = Phase.STOPPING
        self.stale_s = timing.stale_timeout_s
        self.last_frame_at = 0.0
        self.barriers: deque[Callable[[], object]] = deque()
        """Called once a PING sent after every command before it is acknowledged."""
        self._now = 0.0
        self.wall_offset_s = 0.0
        self._out: list[Effect] = []
        self._state: LinkState | None = None
        self._fault_reported = 0
        self._handshake = Handshake(self, stop_first=True)
        self._resend_from: int | None = None
        self._clock_query: PendingCommand | None = None
        self._gaps_before_read = 0
        self._gaps_seen = 0
        self._next_clock_at = math.inf
        self._streaming_since = math.inf
        self._temperatures_asked = False
        self._handlers: dict[type, Callable[[Frame, float], None]] = {
            Ack: self._answer,
            Nak: self._answer,
            Clock: self._answer,
            IdentifyReply: self._answer,
            ProbeEvent: self.intake.probe,
            ButtonEvent: self.intake.button,
            Status: self.stream.status,
            Temperature: self._temperature,  # protocol 1.1 (SPEC section 19)
        }

    # -- the interface of the I/O loop -------------------------------------------------------
    def start(self, now: float, *, stop_first: bool = True) -> list[Effect]:
        """The first command. ``stop_first`` is False for a port whose device last spoke
        another major version: to it nothing but IDENTIFY is sent (section 15)."""
        self._now = self.last_frame_at = now
        self._handshake = Handshake(self, stop_first)
        self._handshake.begin()
        return self._flush()

    def data_received(self, data: bytes, now: float, wall_offset_s: float = 0.0) -> list[Effect]:
        """Bytes read at host monotonic ``now``; ``wall_offset_s`` is unix minus monotonic."""
        self._now, self.wall_offset_s = now, wall_offset_s
        self.stream.feed(data, now)
        self._service(now)
        return self._flush()

    def timer(self, now: float) -> list[Effect]:
        """Time has passed with nothing read: retries, partial frames, periodic commands."""
        self._now = now
        self.stream.expire(now)
        self._service(now)
        return self._flush()

    def close(self, *, stop_stream: bool = False) -> list[Effect]:
        """The connection ends now (``stop_stream``: the daemon stops; tell the arm, once).
        What was read and held for pacing is decoded first: those samples are the arm's."""
        identity = self.identity
        self.stream.flush()
        self.phase = Phase.ENDED
        self.commands.cancel_all()
        if stop_stream and identity is not None and identity.protocol_major == PROTOCOL_MAJOR:
            self.commands.send(StopStream(), self.timing.command_timeout_s, attempts=1)
            self.commands.cancel_all()
        return self._flush()

    @property
    def deadline(self) -> float:
        """When `timer` is next due, host monotonic."""
        due = [self.stream.expiry()]
        command = self.commands.deadline
        if command is not None:
            due.append(command)
        if self.phase is Phase.RUNNING:
            due.append(self.last_frame_at + self.stale_s)
            if not self.commands.outstanding:
                due += [self.stream.restart_at, self._next_clock_at]
                if self.recovery is not None:
                    due.append(self.recovery.due_at)
                if self.barriers:
                    due.append(self._now)
                if not self.stream.device_streaming:
                    due.append(self.last_frame_at + self.stale_s / 2)
        return min(due)

    @property
    def now(self) -> float:
        """The host instant of the call being handled."""
        return self._now

    @property
    def ended(self) -> bool:
        return self.phase is Phase.ENDED

    # -- effects -----------------------------------------------------------------------------
    def _clock(self) -> float:
        return self._now

    def _write(self, data: bytes) -> None:
        self._out.append(Write(data))

    def emit(self, effect: Effect) -> None:
        self._out.append(effect)

    def fail(self, error: LinkError) -> None:
        if self.phase is not Phase.ENDED:
            self.phase = Phase.ENDED
            self._out.append(LinkFailed(error))

    def _flush(self) -> list[Effect]:
        if self.phase is not Phase.ENDED:
            running = self.phase is Phase.RUNNING
            streaming = self.stream.device_streaming
            state = LinkState.HANDSHAKE
            if running:
                state = LinkState.STREAMING if streaming else LinkState.IDLE
            if state is not self._state:
                self._state = state
                self._out.append(StateChanged(state))
            fault = self.stream.fault
            if fault != self._fault_reported:
                self._fault_reported = fault
                if fault:
                    error = ArmFaultError(
                        f"the arm on {self.name} reports fault code {fault} and cannot "
                        "sample; streaming resumes when the fault clears"
                    )
                    self._out.append(Trouble(error, logging.ERROR))
        out, self._out = self._out, []
        return out

    def send(
        self, message: HostMessage, on_done: Callable[[PendingCommand], None]
    ) -> PendingCommand:
        return self.commands.send(message, self.timing.command_timeout_s, on_done)

    # -- the connection procedure's hooks (handshake.py) --------------------------------------
    def adopt(self) -> None:
        """Take the identified device: its clock sync and compensator, its boot's record."""
        identity = self.identity
        assert identity is not None
        self.measurement = Measurement(identity, self.model, self.counters, self.timing.upstream_s)
        self.boot = (identity.serial, identity.boot_id)
        self.recovery = EventRecovery(self.ledger, self.boot)
        self._resend_from = self.ledger.connected(self.boot)

    def request_clock(self) -> None:
        self._clock_query = self.send(GetClock(), self._clock_done)

    def _clock_done(self, pending: PendingCommand) -> None:
        self._clock_query = None
        sync = self.measurement.clock_sync if self.measurement is not None else None
        placed = isinstance(pending.reply, Clock) and sync is not None
        if placed:
            sync.add(pending.sent_at, pending.replied_at, pending.reply.clock)
            if self.intake.contact_pending:
                self._gaps_seen = self._gaps_before_read  # a gap before T0 hid nothing of ours
                self.intake.contact(pending.reply.clock)
        if self.phase is Phase.SYNCING:
            self._handshake.clock_answered(pending, placed)
            return
        if not placed and self._check_answered(pending):
            self.counters.clock_failures += 1
        if self.phase is Phase.RUNNING:
            fast = self._now - self._streaming_since < CLOCK_FAST_PERIOD_S
            self._next_clock_at = self._now + (CLOCK_FAST_S if fast else CLOCK_INTERVAL_S)

    def run(self, rate_hz: int, started: bool) -> None:
        """START_STREAM answered (or refused for a fault): keep the arm streaming at the rate.
        This happens as the answer is handled, so the frames right behind it are judged by it."""
        self.phase = Phase.RUNNING
        self.stale_s = max(self.timing.stale_timeout_s, stale_limit(rate_hz))
        self.stream.keep(rate_hz, started, self._now)
        self._next_clock_at = self._now + CLOCK_FAST_S
        self._streaming_since = self._now
        if self._resend_from is not None:
            self.recovery.ask(self._resend_from, RESEND_COUNT, self._now)

    # -- periodic work -----------------------------------------------------------------------
    def _service(self, now: float) -> None:
        """Timeouts, and the one command that is due, if no command is outstanding."""
        self.commands.expire(now)
        if self.phase is not Phase.RUNNING:
            return
        silent = now - self.last_frame_at
        if silent >= self.stale_s:
            self.fail(
                StaleLinkError(
                    f"no frame from the arm on {self.name} for {silent:.2f} s (limit "
                    f"{self.stale_s:.2f} s): treating the link as disconnected"
                )
            )
            return
        gaps = self.stream.decoder.sequence_gaps
        if gaps != self._gaps_seen:
            # A lost frame may have been a probe event: ask for any the device holds past ours.
            self._gaps_seen = gaps
            first = self.ledger.frames_lost(self.boot)
            if first is not None:
                self.recovery.ask(first, RESEND_COUNT, now, GAP_SETTLE_S)
        if self.commands.outstanding:
            return
        if now >= self.stream.restart_at:
            self.stream.restart_at = math.inf
            self.send(StartStream(self.stream.rate_hz), self._restart_done)
        elif (request := self.recovery.due(now)) is not None:
            self.recovery.sent(self.send(request, self._resend_done))
        elif self.barriers:
            waiting = [self.barriers.popleft() for _ in range(len(self.barriers))]
            self.send(Ping(), lambda pending: self._barrier_done(pending, waiting))
        elif now >= self._next_clock_at:
            self.request_clock()
        elif not self._temperatures_asked and self._speaks_temperature():
            self._temperatures_asked = True  # SPEC section 19; NAK 3: an arm without sensors
            interval = self.model.temperatures.interval_ms
            self.send(SetTemperatureReports(interval), self._check_answered)
        elif not self.stream.device_streaming and silent >= self.stale_s / 2:
            self.send(Ping(), self._check_answered)  # SPEC section 14: never silent for long

    def _speaks_temperature(self) -> bool:
        """A 1.1 device, once the clock is in sync (its reports are placed in time by it)."""
        identity, measurement = self.identity, self.measurement
        return (
            self.model.temperatures.interval_ms > 0
            and identity is not None
            and identity.protocol_minor >= TEMPERATURE_SINCE_MINOR
            and measurement is not None
            and measurement.dated
        )

    def _temperature(self, frame: Frame, received_at: float) -> None:
        self.model.set_temperatures(frame.message.celsius(), received_at)

    def _check_answered(self, pending: PendingCommand) -> bool:
        """Whether it was answered; if not, the link is stale (SPEC section 9 rule 7)."""
        if pending.failed:
            self.fail(
                StaleLinkError(
                    f"{pending.describe()} on {self.name}: treating the link as disconnected"
                )
            )
        return not pending.failed

    def _barrier_done(self, pending: PendingCommand, waiting: list[Callable[[], object]]) -> None:
        if self._check_answered(pending) and pending.acked:
            for done in waiting:
                done()

    def _restart_done(self, pending: PendingCommand) -> None:
        if self._check_answered(pending):
            self.stream.restarted(pending, self._now)

    def _resend_done(self, pending: PendingCommand) -> None:
        if self._check_answered(pending):
            self.recovery.answered(pending, self._now)
        elif self.recovery is not None:
            self.recovery.outstanding = None

    # -- frames other than SAMPLE ------------------------------------------------------------
    def dispatch(self, frame: Frame, received_at: float) -> None:
        """One frame that is not a SAMPLE (the stream keeper hands them over)."""
        handler = self._handlers.get(type(frame.message))
        if handler is not None:
            handler(frame, received_at)

    def _answer(self, frame: Frame, received_at: float) -> None:
        self.commands.handle(frame.message, received_at)

    def note_read(self) -> None:
        """A read is about to be decoded: it may hold T0 (the reply to the first GET_CLOCK)."""
        if self.intake.contact_pending and self._clock_query is not None:
            self._gaps_before_read = self.stream.decoder.sequence_gaps
