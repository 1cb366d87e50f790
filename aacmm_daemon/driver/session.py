"""One connection's worth of protocol: what the host sends, and when.

The receiving half (frames to points and events) is `FrameDispatcher`, which this builds on.
`Session.service` sends the periodic commands, one at a time (SPEC section 9 rule 1): a
stream restart, event re-requests, clock queries and, while the arm does not stream, PINGs.
A command that fails every attempt sets ``failure``: the link is stale (SPEC section 14).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable

from aacmm_daemon.driver.clocksync import ClockSync
from aacmm_daemon.driver.commands import (
    COMMAND_ATTEMPTS,
    COMMAND_TIMEOUT_S,
    CommandChannel,
    PendingCommand,
)
from aacmm_daemon.driver.compensation import Compensator
from aacmm_daemon.driver.dispatcher import RESTART_RETRY_S, FrameDispatcher
from aacmm_daemon.driver.events import RESEND_COUNT, EventLedger
from aacmm_daemon.driver.pipeline import PointPipeline
from aacmm_daemon.driver.recovery import EventRecovery
from aacmm_daemon.driver.statistics import Counters
from firmware_protocol import (
    Clock,
    GetClock,
    HostMessage,
    IdentifyReply,
    NakError,
    Ping,
    StartStream,
)

log = logging.getLogger(__name__)

CLOCK_FAST_S = 0.05
"""GET_CLOCK period just after connecting, while the fit has few pairs."""

CLOCK_FAST_PERIOD_S = 3.0
CLOCK_INTERVAL_S = 0.9839
"""Steady GET_CLOCK period; an odd value (after Klipper) so queries do not beat with others."""

GAP_SETTLE_S = 0.02
"""After a SEQ gap, wait this long (more gaps may follow) before one RESEND_EVENTS."""


class Session(FrameDispatcher):
    """Everything tied to one open port; a reconnect makes a new one."""

    def __init__(
        self,
        write: Callable[[bytes], None],
        pipeline: PointPipeline,
        ledger: EventLedger,
        counters: Counters,
        command_timeout_s: float = COMMAND_TIMEOUT_S,
        clock: Callable[[], float] = time.monotonic,
        wall: Callable[[], float] = time.time,
        *,
        command_attempts: int = COMMAND_ATTEMPTS,
        quiet_s: float = 0.25,
        upstream_s: float = 0.0,
        on_contact: Callable[[int, int, str], object] | None = None,
    ) -> None:
        super().__init__(
            CommandChannel(write, clock, command_attempts), pipeline, ledger, counters, clock, wall
        )
        self.on_contact = on_contact
        self.upstream_s = upstream_s
        """How long a CLOCK frame takes to reach the host (its bytes at the line rate)."""
        self.command_timeout_s = command_timeout_s
        self.quiet_s = quiet_s
        self.failure: str | None = None
        self._streaming_since = math.inf
        self._next_clock_at = math.inf
        self._gaps_seen = 0
        self.barriers: deque[threading.Event] = deque()
        """Set once a PING sent after every command before it is acknowledged (`ArmLink.sync`)."""

    # -- set-up ------------------------------------------------------------------------------
    def adopt(self, identity: IdentifyReply) -> int | None:
        """Take the device's identity; returns the first event id to re-request, if any."""
        self.identity = identity
        self.compensator = Compensator(identity.counts_per_rev)
        # A 1.1 device reads its clock just before the CLOCK frame (SPEC section 13).
        upstream = self.upstream_s if identity.protocol_minor >= 1 else None
        self.clock_sync = ClockSync(identity.clock_hz, upstream_s=upstream)
        self._us_per_tick = 1e6 / identity.clock_hz
        self.boot = (identity.serial, identity.boot_id)
        self.recovery = EventRecovery(self.ledger, self.boot)
        return self.ledger.connected(self.boot)

    def request_clock(self) -> PendingCommand:
        self._clock_query = self._send(GetClock(), self._clock_done)
        return self._clock_query

    def start(self, rate_hz: int, resend_from: int | None) -> PendingCommand:
        """START_STREAM, the last step of the connection procedure.

        Once it is acknowledged, or refused with NAK 3 (the arm is at fault), the session
        keeps the arm streaming at ``rate_hz``: it schedules clock queries and the re-request
        of ``resend_from`` onwards, and restarts the stream whenever the arm stops it. This
        happens as the answer is handled, so frames right behind it are judged by it.
        """

        def answered(pending: PendingCommand) -> None:
            if pending.acked or pending.nak_error == NakError.NOT_ALLOWED:
                self._keep_streaming(rate_hz, resend_from, pending.acked)

        return self._send(StartStream(rate_hz), answered)

    def _keep_streaming(self, rate_hz: int, resend_from: int | None, started: bool) -> None:
        now = self._now
        self._rate = rate_hz
        self.device_streaming = started
        self._restart_at = math.inf if started else now + RESTART_RETRY_S
        self._next_clock_at = now + CLOCK_FAST_S
        self._streaming_since = now
        if resend_from is not None:
            self.recovery.ask(resend_from, RESEND_COUNT, now)

    # -- periodic work -----------------------------------------------------------------------
    def service(self, now: float) -> None:
        """Timeouts, and the one command that is due, if no command is outstanding."""
        self._now = now
        self.commands.expire(now)
        if self._rate is None:
            return
        gaps = self.decoder.sequence_gaps
        if gaps != self._gaps_seen:
            # A lost frame may have been a probe event: ask for any the device holds past ours.
            self._gaps_seen = gaps
            first = self.ledger.frames_lost(self.boot)
            if first is not None:
                self.recovery.ask(first, RESEND_COUNT, now, GAP_SETTLE_S)
        if self.commands.outstanding:
            return
        if now >= self._restart_at:
            self._restart_at = math.inf
            self._send(StartStream(self._rate), self._restart_done)
        elif (request := self.recovery.due(now)) is not None:
            self.recovery.sent(self._send(request, self._resend_done))
        elif self.barriers:
            waiting = [self.barriers.popleft() for _ in range(len(self.barriers))]
            self._send(Ping(), lambda pending: self._barrier_done(pending, waiting))
        elif now >= self._next_clock_at:
            self.request_clock()
        elif not self.device_streaming and now - self.last_frame_at >= self.quiet_s:
            self._send(Ping(), self._ping_done)  # SPEC section 14: never silent for long

    def _send(
        self, message: HostMessage, on_done: Callable[[PendingCommand], None]
    ) -> PendingCommand:
        return self.commands.send(message, self.command_timeout_s, on_done)

    def _check_answered(self, pending: PendingCommand) -> bool:
        """Whether it was answered; if not, the link is stale (SPEC section 9 rule 7)."""
        if pending.failed and self.failure is None:
            self.failure = pending.describe()
        return not pending.failed

    def _barrier_done(self, pending: PendingCommand, waiting: list[threading.Event]) -> None:
        if self._check_answered(pending) and pending.acked:
            for event in waiting:
                event.set()

    def _ping_done(self, pending: PendingCommand) -> None:
        self._check_answered(pending)

    def _restart_done(self, pending: PendingCommand) -> None:
        if not self._check_answered(pending):
            return
        if pending.acked:
            self.device_streaming = True
            log.info("the arm streams again at %d Hz", self._rate)
            return
        if pending.nak_error != NakError.NOT_ALLOWED:
            log.warning("%s; trying again in %.0f s", pending.describe(), RESTART_RETRY_S)
        self._restart_at = self._now + RESTART_RETRY_S

    def _clock_done(self, pending: PendingCommand) -> None:
        self._clock_query = None
        sync = self.clock_sync
        if isinstance(pending.reply, Clock) and sync is not None:
            sync.add(pending.sent_at, pending.replied_at, pending.reply.clock)
            if self._contact_pending:
                self._contact(pending.reply.clock)
        elif self._check_answered(pending):
            self.counters.clock_failures += 1
        if self._rate is not None:
            fast = self._now - self._streaming_since < CLOCK_FAST_PERIOD_S
            self._next_clock_at = self._now + (CLOCK_FAST_S if fast else CLOCK_INTERVAL_S)

    def _contact(self, ticks: int) -> None:
        """The first CLOCK of this connection: T0 for a new boot; early frames can be placed."""
        self._contact_pending = False
        self._gaps_seen = self._gaps_before_read  # a gap before T0 hid nothing of ours
        identity = self.identity
        if self.ledger.contact(self.boot, ticks) and self.on_contact is not None:
            # Durable before any event is judged owned: a restart must find this same T0.
            self.on_contact(identity.boot_id, ticks, identity.serial)
        early, self._early = self._early, []
        for frame in early:
            self._handlers[type(frame.message)](frame, self._now)

    def _resend_done(self, pending: PendingCommand) -> None:
        if self._check_answered(pending):
            self.recovery.answered(pending, self._now)
        else:
            self.recovery.outstanding = None
