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

import enum
import logging
import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from aacmm_daemon.driver.commands import (
    COMMAND_ATTEMPTS,
    COMMAND_TIMEOUT_S,
    CommandChannel,
    PendingCommand,
)
from aacmm_daemon.driver.compensation import (
    CompensationError,
    CompensationModel,
    encoder_error_joints,
)
from aacmm_daemon.driver.effects import (
    ButtonReady,
    Contact,
    Effect,
    LinkFailed,
    StateChanged,
    TriggerReady,
    Trouble,
    Write,
)
from aacmm_daemon.driver.errors import (
    ArmFaultError,
    HandshakeError,
    IncompatibleDeviceError,
    LinkError,
    StaleLinkError,
)
from aacmm_daemon.driver.events import RESEND_COUNT, BootKey, EventLedger
from aacmm_daemon.driver.measurement import Measurement
from aacmm_daemon.driver.points import ButtonChange, TriggerEvent
from aacmm_daemon.driver.recovery import EventRecovery
from aacmm_daemon.driver.statistics import Counters, LinkState
from aacmm_daemon.driver.stream_state import StreamKeeper
from firmware_protocol import (
    PROTOCOL_MAJOR,
    Ack,
    ButtonEvent,
    Clock,
    Flag,
    Frame,
    GetClock,
    HostMessage,
    Identify,
    IdentifyReply,
    Nak,
    NakError,
    Ping,
    ProbeEvent,
    StartStream,
    Status,
    StopStream,
)

log = logging.getLogger(__name__)

CLOCK_BURST = 8
"""GET_CLOCK round trips during the handshake, before the first sample is accepted."""

CLOCK_FAST_S = 0.05
CLOCK_FAST_PERIOD_S = 3.0
CLOCK_INTERVAL_S = 0.9839
"""GET_CLOCK every 50 ms for 3 s after connecting, then about every second; an odd value
(after Klipper) so queries do not beat with other periodic work."""

GAP_SETTLE_S = 0.02
"""After a SEQ gap, wait this long (more gaps may follow) before one RESEND_EVENTS."""


def stale_limit(rate_hz: int) -> float:
    """SPEC section 14: the least stale timeout at a rate, min(max(10 / rate, 0.1 s), 2.5 s)."""
    return min(max(10.0 / rate_hz, 0.1), 2.5)


class Phase(enum.Enum):
    STOPPING = "stopping"
    IDENTIFYING = "identifying"
    SYNCING = "syncing"
    STARTING = "starting"
    RUNNING = "running"
    ENDED = "ended"


@dataclass(frozen=True, slots=True)
class LinkTiming:
    """The numbers of one connection (SPEC sections 6, 9, 14)."""

    rate_hz: int = 1000
    stale_timeout_s: float = 0.5
    command_timeout_s: float = COMMAND_TIMEOUT_S
    command_attempts: int = COMMAND_ATTEMPTS
    idle_s: float = 0.02
    """A partial frame with no byte for this long is garbage (the host's T_idle)."""
    upstream_s: float = 0.0
    """How long a CLOCK frame takes to reach the host (its bytes at the line rate)."""


class HostProtocol:
    """One connection to one arm, from the first command to the end; a reconnect makes a new
    one. Not thread-safe: one I/O loop drives it."""

    def __init__(
        self,
        model: CompensationModel,
        ledger: EventLedger,
        counters: Counters,
        timing: LinkTiming = LinkTiming(),
        name: str = "the arm",
    ) -> None:
        self.model = model
        self.ledger = ledger
        self.counters = counters
        self.timing = timing
        self.name = name
        self.commands = CommandChannel(self._write, self._clock, timing.command_attempts)
        self.stream = StreamKeeper(self, counters)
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
        self._stop_first = True
        self._identify_tries = 0
        self._burst = 0
        self._resend_from: int | None = None
        self._early: list[Frame] = []
        self._contact_pending = True
        self._clock_query: PendingCommand | None = None
        self._gaps_before_read = 0
        self._gaps_seen = 0
        self._next_clock_at = math.inf
        self._streaming_since = math.inf
        self._handlers: dict[type, Callable[[Frame, float], None]] = {
            Ack: self._answer,
            Nak: self._answer,
            Clock: self._answer,
            IdentifyReply: self._answer,
            ProbeEvent: self._probe,
            ButtonEvent: self._button,
            Status: self.stream.status,
        }

    # -- the interface of the I/O loop -------------------------------------------------------
    def start(self, now: float, *, stop_first: bool = True) -> list[Effect]:
        """The first command. ``stop_first`` is False for a port whose device last spoke
        another major version: to it nothing but IDENTIFY is sent (section 15)."""
        self._now = self.last_frame_at = now
        self._stop_first = stop_first
        if stop_first:
            self._send(StopStream(), self._stopped)
        else:
            self._identify()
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
        """The connection ends now (``stop_stream``: the daemon stops; tell the arm, once)."""
        identity = self.identity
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
    def ended(self) -> bool:
        return self.phase is Phase.ENDED

    # -- effects -----------------------------------------------------------------------------
    def _clock(self) -> float:
        return self._now

    def _write(self, data: bytes) -> None:
        self._out.append(Write(data))

    def emit(self, effect: Effect) -> None:
        self._out.append(effect)

    def _fail(self, error: LinkError) -> None:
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
                    self._out.append(
                        Trouble(
                            ArmFaultError(
                                f"the arm on {self.name} reports fault code {fault} and cannot sample; "
                                "streaming resumes when the fault clears"
                            ),
                            logging.ERROR,
                        )
                    )
        out, self._out = self._out, []
        return out

    def _send(
        self, message: HostMessage, on_done: Callable[[PendingCommand], None]
    ) -> PendingCommand:
        return self.commands.send(message, self.timing.command_timeout_s, on_done)

    # -- the connection procedure (SPEC section 16) ------------------------------------------
    def _answered(self, pending: PendingCommand) -> bool:
        """Whether the command got an answer; if not, the handshake has failed."""
        if pending.failed and self.phase is not Phase.ENDED:
            self._fail(
                HandshakeError(
                    f"no valid answer to {pending.name} from {self.name} after "
                    f"{len(pending.sends)} attempts: is this an AACMM arm, powered, on the right "
                    "port and baud rate?"
                )
            )
        return not pending.failed and self.phase is not Phase.ENDED

    def _stopped(self, pending: PendingCommand) -> None:
        if self._answered(pending):
            self._identify() if self._stop_first else self._adopt()

    def _identify(self) -> None:
        self.phase = Phase.IDENTIFYING
        self._identify_tries += 1
        self._send(Identify(), self._identified)

    def _identified(self, pending: PendingCommand) -> None:
        if not self._answered(pending):
            return
        if not pending.acked:
            self._fail(
                HandshakeError(f"the arm on {self.name} refused IDENTIFY: {pending.describe()}")
            )
            return
        if not isinstance(pending.reply, IdentifyReply):
            if self._identify_tries < self.commands.attempts:
                log.info("IDENTIFY was acknowledged without its reply; asking again")
                self._identify()
            else:
                self._fail(
                    HandshakeError(
                        f"the arm on {self.name} sent no IDENTIFY_REPLY in "
                        f"{self._identify_tries} tries"
                    )
                )
            return
        identity = self.identity = pending.reply
        if identity.protocol_major != PROTOCOL_MAJOR:
            self._fail(
                IncompatibleDeviceError(
                    f"the arm on {self.name} (serial {identity.serial}, firmware "
                    f"{'.'.join(map(str, identity.firmware))}) speaks protocol "
                    f"{identity.protocol_major}.{identity.protocol_minor}; this daemon speaks "
                    f"{PROTOCOL_MAJOR}.x. Update the daemon or the arm's firmware so they match."
                )
            )
        elif not self._stop_first:  # it spoke another major before: now STOP_STREAM (1.1)
            log.info("the arm on %s speaks protocol %d.x again", self.name, PROTOCOL_MAJOR)
            self.phase = Phase.STOPPING
            self._send(StopStream(), self._stopped)
        else:
            self._adopt()

    def _adopt(self) -> None:
        identity = self.identity
        assert identity is not None
        try:
            self.measurement = Measurement(
                identity, self.model, self.counters, self.timing.upstream_s
            )
        except (CompensationError, ValueError) as exc:
            self._fail(HandshakeError(f"the arm on {self.name} sent an unusable identity: {exc}"))
            return
        self.boot = (identity.serial, identity.boot_id)
        self.recovery = EventRecovery(self.ledger, self.boot)
        self._resend_from = self.ledger.connected(self.boot)
        self.phase, self._burst = Phase.SYNCING, CLOCK_BURST
        self._request_clock()

    def _request_clock(self) -> None:
        self._clock_query = self._send(GetClock(), self._clock_done)

    def _clock_done(self, pending: PendingCommand) -> None:
        self._clock_query = None
        sync = self.measurement.clock_sync if self.measurement is not None else None
        if isinstance(pending.reply, Clock) and sync is not None:
            sync.add(pending.sent_at, pending.replied_at, pending.reply.clock)
            if self._contact_pending:
                self._contact(pending.reply.clock)
        elif self.phase is Phase.SYNCING:
            if not self._answered(pending):
                return
            self.counters.clock_failures += 1
        elif self._check_answered(pending):
            self.counters.clock_failures += 1
        if self.phase is Phase.SYNCING:
            self._burst -= 1
            self._request_clock() if self._burst > 0 else self._start_stream()
        elif self.phase is Phase.RUNNING:
            fast = self._now - self._streaming_since < CLOCK_FAST_PERIOD_S
            self._next_clock_at = self._now + (CLOCK_FAST_S if fast else CLOCK_INTERVAL_S)

    def _start_stream(self) -> None:
        identity = self.identity
        assert identity is not None
        rate = min(self.timing.rate_hz, identity.max_rate_hz)
        if rate < self.timing.rate_hz:
            log.warning(
                "the arm streams at most %d Hz; using that instead of %d Hz",
                rate,
                self.timing.rate_hz,
            )
        self.phase = Phase.STARTING

        def answered(pending: PendingCommand) -> None:
            if not self._answered(pending):
                return
            if pending.acked or pending.nak_error == NakError.NOT_ALLOWED:
                self._run(rate, pending.acked)
            else:
                self._fail(
                    HandshakeError(
                        f"the arm on {self.name} would not start streaming: {pending.describe()}"
                    )
                )

        self._send(StartStream(rate), answered)

    def _run(self, rate_hz: int, started: bool) -> None:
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
        if silent > self.stale_s:
            self._fail(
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
            self._send(StartStream(self.stream.rate_hz), self._restart_done)
        elif (request := self.recovery.due(now)) is not None:
            self.recovery.sent(self._send(request, self._resend_done))
        elif self.barriers:
            waiting = [self.barriers.popleft() for _ in range(len(self.barriers))]
            self._send(Ping(), lambda pending: self._barrier_done(pending, waiting))
        elif now >= self._next_clock_at:
            self._request_clock()
        elif not self.stream.device_streaming and silent >= self.stale_s / 2:
            self._send(Ping(), self._check_answered)  # SPEC section 14: never silent for long

    def _check_answered(self, pending: PendingCommand) -> bool:
        """Whether it was answered; if not, the link is stale (SPEC section 9 rule 7)."""
        if pending.failed:
            self._fail(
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

    def _contact(self, ticks: int) -> None:
        """The first CLOCK of this connection: T0 for a new boot; early frames can be placed."""
        self._contact_pending = False
        self._gaps_seen = self._gaps_before_read  # a gap before T0 hid nothing of ours
        serial, boot_id = self.boot
        if self.ledger.contact(self.boot, ticks):
            # Durable before any event is judged owned: a restart must find this same T0.
            self._out.append(Contact(serial, boot_id, ticks))
        early, self._early = self._early, []
        for frame in early:
            self.dispatch(frame, self._now)

    def note_read(self) -> None:
        """A read is about to be decoded: it may hold T0 (the reply to the first GET_CLOCK)."""
        if self._contact_pending and self._clock_query is not None:
            self._gaps_before_read = self.stream.decoder.sequence_gaps

    def _probe(self, frame: Frame, received_at: float) -> None:
        event: ProbeEvent = frame.message
        measurement = self.measurement
        if measurement is None or not measurement.dated:
            self._early.append(frame)  # placed in time, hence owned or not, after the CLOCK
            return
        replayed = bool(event.flags & Flag.REPLAY)
        recovery = self.recovery
        if replayed and recovery.outstanding is not None:
            self.commands.touch(received_at)  # SPEC section 9 rule 7
            recovery.replayed(event.event_id, received_at)
        device_us, ticks, host = measurement.times(event.time, received_at, self.wall_offset_s)
        deliver, wanted = self.ledger.accept(self.boot, event.event_id, ticks)
        # While a RESEND_EVENTS is out, its answer asks for whatever is still wanted.
        if wanted and recovery.outstanding is None and (request := self.ledger.wanted(self.boot)):
            log.warning(
                "probe trigger %d: re-requesting the ids from %d", event.event_id, request[0]
            )
            recovery.ask(*request, received_at)
        if not deliver:
            return
        point = measurement.point(frame.seq, device_us, host, event.counts, event.flags)
        if point is None:
            self.counters.encoder_error_frames += 1
            self.counters.triggers_rejected += 1
            log.error(
                "probe trigger %d discarded: encoder error on joint(s) %s at the trigger instant",
                event.event_id,
                encoder_error_joints(event.flags),
            )
            return
        serial, boot_id = self.boot
        self._out.append(
            TriggerReady(TriggerEvent(event.event_id, boot_id, point, replayed, serial=serial))
        )

    def _button(self, frame: Frame, received_at: float) -> None:
        event: ButtonEvent = frame.message
        measurement = self.measurement
        if measurement is None or not measurement.dated:
            self._early.append(frame)
            return
        device_us, _, host = measurement.times(event.time, received_at, self.wall_offset_s)
        self._out.append(ButtonReady(ButtonChange(device_us, host, event.buttons, event.changed)))
