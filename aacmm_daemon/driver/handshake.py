"""The connection procedure of SPEC section 16, run on a fresh session by the reader thread.

STOP_STREAM first (section 14, "Host change": a known state, the previous host's SAMPLEs and
overrun flag gone, and its ACK proves the link), IDENTIFY and the version check, a burst of
GET_CLOCKs (the first one is first contact with a new boot, section 11.2), START_STREAM.
Frames that arrive meanwhile are taken as they come (section 14). A command that gets no
answer after all its attempts ends the handshake with a ``HandshakeError``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from aacmm_daemon.driver.commands import PendingCommand
from aacmm_daemon.driver.compensation import CompensationError
from aacmm_daemon.driver.errors import HandshakeError, IncompatibleDeviceError
from aacmm_daemon.driver.session import Session
from firmware_protocol import (
    PROTOCOL_MAJOR,
    HostMessage,
    Identify,
    IdentifyReply,
    NakError,
    StopStream,
)

log = logging.getLogger(__name__)

CLOCK_BURST = 8
"""GET_CLOCK round trips during the handshake, before the first sample is accepted."""


class Handshake:
    """One run of the connection procedure; ``identity`` is kept even when it is refused."""

    def __init__(
        self,
        url: str,
        session: Session,
        pump: Callable[[], object],
        stopping: threading.Event,
        command_timeout_s: float,
    ) -> None:
        self.url = url
        self.session = session
        self._pump = pump
        self._stopping = stopping
        self._timeout_s = command_timeout_s
        self.identity: IdentifyReply | None = None

    def run(self, rate_hz: int, stop_first: bool = True) -> int | None:
        """Connect; the rate asked of the arm, or None if stop() came first.

        ``stop_first`` is False for a device that last spoke another major version: to it
        this daemon sends nothing but IDENTIFY (section 15) until a reply shows a device of
        this major version (another arm plugged in, or the firmware updated); STOP_STREAM
        then follows, and the connection goes on as usual.
        """
        session = self.session
        if stop_first and self._stopped(self._answered(self._command(StopStream()))):
            return None
        identity = self._identify()
        if identity is None:
            return None
        self.identity = identity
        compatible = identity.protocol_major == PROTOCOL_MAJOR
        if compatible and not stop_first:
            log.info("the arm on %s speaks protocol %d.x again", self.url, PROTOCOL_MAJOR)
            if self._stopped(self._answered(self._command(StopStream()))):
                return None
        if not compatible:
            raise IncompatibleDeviceError(
                f"the arm on {self.url} (serial {identity.serial}, firmware "
                f"{'.'.join(map(str, identity.firmware))}) speaks protocol "
                f"{identity.protocol_major}.{identity.protocol_minor}; this daemon speaks "
                f"{PROTOCOL_MAJOR}.x. Update the daemon or the arm's firmware so they match."
            )
        try:
            resend_from = session.adopt(identity)
        except (CompensationError, ValueError) as exc:
            raise HandshakeError(f"the arm on {self.url} sent an unusable identity: {exc}") from exc
        for _ in range(CLOCK_BURST):
            if self._stopped(self._answered(self._wait(session.request_clock()))):
                return None
        rate = min(rate_hz, identity.max_rate_hz)
        if rate < rate_hz:
            log.warning("the arm streams at most %d Hz; using that instead of %d Hz", rate, rate_hz)
        pending = self._answered(self._wait(session.start(rate, resend_from)))
        if self._stopped(pending):
            return None
        if not pending.acked and pending.nak_error != NakError.NOT_ALLOWED:
            raise HandshakeError(
                f"the arm on {self.url} would not start streaming: {pending.describe()}"
            )
        return rate

    def _identify(self) -> IdentifyReply | None:
        """IDENTIFY until an ACK comes with its reply (the reply alone may be lost)."""
        attempts = self.session.commands.attempts
        for _ in range(attempts):
            pending = self._answered(self._command(Identify()))
            if self._stopped(pending):
                return None
            if not pending.acked:
                raise HandshakeError(
                    f"the arm on {self.url} refused IDENTIFY: {pending.describe()}"
                )
            if isinstance(pending.reply, IdentifyReply):
                return pending.reply
            log.info("IDENTIFY was acknowledged without its reply; asking again")
        raise HandshakeError(f"the arm on {self.url} sent no IDENTIFY_REPLY in {attempts} tries")

    def _command(self, message: HostMessage) -> PendingCommand:
        return self._wait(self.session.commands.send(message, self._timeout_s))

    def _wait(self, pending: PendingCommand) -> PendingCommand:
        """Process everything that arrives (retrying as due) until the command is done."""
        while not pending.done and not self._stopping.is_set():
            self._pump()
            self.session.commands.expire(time.monotonic())
        return pending

    def _stopped(self, pending: PendingCommand) -> bool:
        return self._stopping.is_set() and not pending.done

    def _answered(self, pending: PendingCommand) -> PendingCommand:
        if pending.failed:
            raise HandshakeError(
                f"no valid answer to {pending.name} from {self.url} after "
                f"{len(pending.sends)} attempts: is this an AACMM arm, powered, on the right "
                "port and baud rate?"
            )
        return pending
