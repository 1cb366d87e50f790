"""The RESEND_EVENTS side of a connection: what to ask for next, and what a replay means.

Requests merge (one range, from the lowest id wanted to the highest), because the host has at
most one outstanding (SPEC section 9 rule 1). A request that gets no further is asked again
after a growing delay; the replay of the last id of a full range asks on from the next id
(SPEC section 11.3).
"""

from __future__ import annotations

import logging
import math

from aacmm_daemon.driver.commands import PendingCommand
from aacmm_daemon.driver.events import LAST_EVENT_ID, RESEND_COUNT, BootKey, EventLedger
from firmware_protocol import NakError, ResendEvents

log = logging.getLogger(__name__)

RETRY_S = 0.25
RETRY_MAX_S = 4.0


class EventRecovery:
    """Re-requests of one connection to one boot; the ledger judges what arrives."""

    def __init__(self, ledger: EventLedger, boot: BootKey) -> None:
        self.ledger = ledger
        self.boot = boot
        self.outstanding: PendingCommand | None = None
        self._first: int | None = None
        self._end = 0
        self._due_at = math.inf
        self._retry_s = RETRY_S
        self._oldest_replay: int | None = None

    def ask(self, first: int, count: int, now: float, delay_s: float = 0.0) -> None:
        """Ask for ids ``first`` .. ``first + count - 1``, merged with what is already asked."""
        end = min(first + count, LAST_EVENT_ID + 1)
        if self._first is None:
            self._first, self._end = first, end
        else:
            self._first = min(self._first, first)
            self._end = max(self._end, end)
        self._due_at = min(self._due_at, now + delay_s)

    @property
    def due_at(self) -> float:
        """When the next request is due (infinity when nothing is asked or one is out)."""
        return math.inf if self.outstanding is not None else self._due_at

    def due(self, now: float) -> ResendEvents | None:
        """The request to send now, if one is due (the caller sends it and calls ``sent``)."""
        if self._first is None or now < self._due_at or self.outstanding is not None:
            return None
        first, end = self._first, self._end
        self._first, self._due_at = None, math.inf
        return ResendEvents(first, min(end - first, RESEND_COUNT))

    def sent(self, pending: PendingCommand) -> None:
        self.outstanding = pending
        self._oldest_replay = None

    def replayed(self, event_id: int, now: float) -> None:
        """A replay for the outstanding request (the caller restarts the command's timer)."""
        assert self.outstanding is not None
        oldest = self._oldest_replay
        self._oldest_replay = event_id if oldest is None else min(oldest, event_id)
        request: ResendEvents = self.outstanding.message
        last = request.first_event_id + request.count - 1
        if request.count == RESEND_COUNT and event_id == last and event_id < LAST_EVENT_ID:
            self.ask(event_id + 1, RESEND_COUNT, now)  # more may be held beyond the range

    def answered(self, pending: PendingCommand, now: float) -> None:
        """The ACK or NAK of the outstanding request: settle what is lost, ask for the rest."""
        self.outstanding = None
        request: ResendEvents = pending.message
        if pending.nak_error == NakError.EVENT_GONE:
            self.ledger.gone(self.boot, request.first_event_id, request.count, self._oldest_replay)
        elif not pending.acked:
            log.warning("%s; asking again", pending.describe())
        wanted = self.ledger.wanted(self.boot)
        if wanted is None:
            self._retry_s = RETRY_S
            return
        progress = pending.acked and wanted[0] != request.first_event_id
        self.ask(*wanted, now, 0.0 if progress else self._backoff())

    def _backoff(self) -> float:
        delay = self._retry_s
        self._retry_s = min(2 * delay, RETRY_MAX_S)
        return delay
