"""Host commands and their answers: SEQ numbering, ACK/NAK matching, timeouts and retries.

SPEC section 9: one command outstanding at a time (rule 1); each is answered by exactly one
ACK or NAK carrying the command's SEQ, with IDENTIFY_REPLY or CLOCK just before it (rule 3).
A command not answered in time is sent again as a new frame with a new SEQ, up to a number
of attempts, and a late answer to any attempt is accepted (rule 7). A CLOCK names its
command's SEQ, an IDENTIFY_REPLY does not, so the newest one is held until the ACK of an
IDENTIFY claims it.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field

from firmware_protocol import (
    Ack,
    Clock,
    GetClock,
    HostMessage,
    Identify,
    IdentifyReply,
    MessageType,
    Nak,
    NakError,
    encode,
)

log = logging.getLogger(__name__)

Reply = Ack | Nak | Clock | IdentifyReply

COMMAND_TIMEOUT_S = 0.2
COMMAND_ATTEMPTS = 3
"""SPEC section 9 rule 7: 200 ms for the answer, three attempts in total."""


@dataclass(slots=True, eq=False)
class PendingCommand:
    """One command and its attempts; ``done`` once answered or given up (answer None)."""

    message: HostMessage
    timeout_s: float
    attempts: int
    on_done: Callable[[PendingCommand], None] | None = None
    sends: dict[int, float] = field(default_factory=dict)
    """SEQ of every attempt so far, with the host instant it was written."""
    deadline: float = 0.0
    answer: Ack | Nak | None = None
    reply: Clock | IdentifyReply | None = None
    sent_at: float | None = None
    """When the attempt that ``reply`` answers was written (the clock sync's round trip)."""
    replied_at: float | None = None
    done: bool = False

    @property
    def seq(self) -> int:
        """The SEQ of the latest attempt."""
        return next(reversed(self.sends))

    @property
    def acked(self) -> bool:
        return isinstance(self.answer, Ack)

    @property
    def failed(self) -> bool:
        """Every attempt went unanswered: the link is stale (SPEC section 14)."""
        return self.done and self.answer is None

    @property
    def nak_error(self) -> int | None:
        return self.answer.error if isinstance(self.answer, Nak) else None

    @property
    def name(self) -> str:
        """The command's name as SPEC.md spells it (STOP_STREAM, GET_CLOCK, ...)."""
        return MessageType(self.message.TYPE).name

    def describe(self) -> str:
        if self.answer is None:
            tries = len(self.sends)
            return f"{self.name} was not answered ({tries} attempt{'s' * (tries != 1)})"
        if isinstance(self.answer, Nak):
            try:
                why = NakError(self.answer.error).name.lower().replace("_", " ")
            except ValueError:
                why = f"error {self.answer.error}"
            return f"{self.name} was refused ({why})"
        return f"{self.name} was acknowledged"


class CommandChannel:
    """Sends commands through ``write`` and pairs the device's answers with them."""

    def __init__(
        self,
        write: Callable[[bytes], None],
        clock: Callable[[], float] = time.monotonic,
        attempts: int = COMMAND_ATTEMPTS,
    ) -> None:
        if attempts < 1:
            raise ValueError(f"a command needs at least one attempt, got {attempts}")
        self._write = write
        self._clock = clock
        self.attempts = attempts
        self._seq = 0
        self._current: PendingCommand | None = None
        self._identify_reply: IdentifyReply | None = None
        self.unmatched = 0
        self.retries = 0

    @property
    def outstanding(self) -> bool:
        return self._current is not None

    @property
    def deadline(self) -> float | None:
        """When the outstanding command's answer is late (a retry or giving up is due)."""
        return None if self._current is None else self._current.deadline

    def send(
        self,
        message: HostMessage,
        timeout_s: float,
        on_done: Callable[[PendingCommand], None] | None = None,
        attempts: int | None = None,
    ) -> PendingCommand:
        """Write the command now; the caller sends the next one only after this is done."""
        if self._current is not None:
            raise RuntimeError(
                f"{MessageType(message.TYPE).name} sent while {self._current.name} is outstanding "
                "(SPEC section 9 rule 1)"
            )
        pending = PendingCommand(message, timeout_s, attempts or self.attempts, on_done)
        self._current = pending
        self._transmit(pending)
        return pending

    def _transmit(self, pending: PendingCommand) -> None:
        """One attempt: a new SEQ, its send instant taken just before the write (clock sync)."""
        seq = self._seq
        self._seq = (seq + 1) & 0xFF
        data = encode(pending.message, seq)
        now = self._clock()
        pending.sends[seq] = now
        pending.deadline = now + pending.timeout_s
        self._write(data)

    def handle(self, message: Reply, received_at: float) -> None:
        """An answer frame from the device."""
        if isinstance(message, IdentifyReply):
            self._identify_reply = message
            return
        pending = self._current
        if pending is None or message.acked_seq not in pending.sends:
            self._ignore(message)
            return
        if isinstance(message, Clock):
            if isinstance(pending.message, GetClock):
                pending.reply, pending.replied_at = message, received_at
                pending.sent_at = pending.sends[message.acked_seq]
            else:
                self._ignore(message)
            return
        if message.acked_type != pending.message.TYPE:
            self._ignore(message)
            return
        if isinstance(pending.message, Identify):
            pending.reply, self._identify_reply = self._identify_reply, None
            pending.replied_at = received_at
        pending.answer = message
        self._finish()

    def _ignore(self, message: Reply) -> None:
        self.unmatched += 1
        log.debug("answer %s matches no command in flight", message)

    def touch(self, now: float) -> None:
        """Restart the timer of the outstanding command (a RESEND_EVENTS replay arrived)."""
        if self._current is not None:
            self._current.deadline = now + self._current.timeout_s

    def expire(self, now: float) -> None:
        """Retry an unanswered command with a new SEQ, or give up after its last attempt."""
        pending = self._current
        if pending is None or now < pending.deadline:
            return
        if len(pending.sends) < pending.attempts:
            self.retries += 1
            log.debug("%s not answered in %.3f s: again", pending.name, pending.timeout_s)
            self._transmit(pending)
        else:
            self._finish()

    def cancel_all(self) -> None:
        """The connection is closing: the outstanding command, if any, ends unanswered."""
        if self._current is not None:
            self._finish()

    def _finish(self) -> None:
        pending, self._current = self._current, None
        assert pending is not None
        pending.done = True
        if pending.on_done is not None:
            pending.on_done(pending)
